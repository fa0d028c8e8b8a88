"""Training the skeleton CNN (PyTorch, an optional extra: `pip install torch==2.13.0 onnx matplotlib`).

Nothing here is imported by the nodes; `pose_inference` only needs onnxruntime.
"""

# Learning-rate schedules of `radarpose train` (here, without torch: the command line lists them).
LR_SCHEDULES = ("plateau", "cosine")
# Network heads of `radarpose train --head` (views: "integral" is IntegralViewCnn).
HEADS = ("dense", "integral")
