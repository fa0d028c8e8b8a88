"""Training the skeleton CNN (PyTorch, an optional extra: `pip install torch==2.13.0 onnx matplotlib`).

Nothing here is imported by the nodes; `pose_inference` only needs onnxruntime.
"""

# The initial learning rate of `radarpose train --lr` (Adam's; the study's).
LEARNING_RATE = 5e-4
# Learning-rate schedules of `radarpose train` (here, without torch: the command line lists them).
LR_SCHEDULES = ("plateau", "cosine")
# Network heads of `radarpose train --head` (views: "integral" is IntegralViewCnn).
HEADS = ("dense", "integral")
# Regularisation of the dense layers by default (the study's: L2 1e-4 through Adam's weight_decay, dropout 0.3).
WEIGHT_DECAY = 1e-4
DROPOUT = 0.3
