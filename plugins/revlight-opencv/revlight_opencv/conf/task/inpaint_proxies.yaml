# Proxies densified by OpenCV's inpainting (the revlight-opencv plugin's pipeline stage 'inpaint').
name: inpaint_proxies  # registered task
radius: 5.0            # px around a hole that cv2.inpaint draws from
method: ns             # ns (Navier-Stokes) or telea (fast marching: 0.9 px off a plane where ns is 0.04 px)
right: false           # also inpaint the right-view proxies (task.proxies_right), for flip-and-swap training
proxies_right: null    # the right-view proxies' folder (the pipeline wires it)
overwrite: false       # rewrite frames already written (false: resume)
