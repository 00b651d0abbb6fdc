# A trained backbone (ckpt=PATH) as a deployable file: output_dir/model.pt or model.onnx.
name: export        # registered task
format: torchscript # torchscript (always) or onnx (needs the onnx package: pip install -e ".[onnx]")
height: 384         # the exported input size (a traced graph is fixed to it), rounded up to
width: 1280         # the network's multiple; KITTI's frames pad to 384 x 1280
batch: 1            # the exported batch size
check: true         # compare the exported model with the eager one on a random pair
dynamic: false      # onnx: one graph for any H and W
exporter: dynamo    # onnx: dynamo (PyTorch's dynamo-based exporter, every backbone, needs onnxscript) or torchscript (the older one: Stereodepth and iResNet only)
