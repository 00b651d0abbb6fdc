"""revlight-opencv: OpenCV's StereoSGBM and StereoBM as revlight matchers.

revlight loads this module through the entry point ``revlight.plugins``; the registrations
below are lazy, so OpenCV is imported only when one of the matchers is built.
"""

import revlight

revlight.register("matcher", "opencv_sgbm", "revlight_opencv.matchers:OpenCVSGBM")
revlight.register("matcher", "opencv_bm", "revlight_opencv.matchers:OpenCVBM")
# a pipeline stage and the task it runs: proxies densified by OpenCV's inpainting
revlight.register("task", "inpaint_proxies", "revlight_opencv.inpaint:inpaint_proxies")
revlight.register("stage", "inpaint", "revlight_opencv.inpaint:STAGE")
