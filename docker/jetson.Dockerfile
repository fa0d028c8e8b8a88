# radarpose_ros on a Jetson (JetPack 6 / L4T r36, aarch64) with the GPU: ROS 2 Jazzy in a container.
#
# Why a container: JetPack 6 is Ubuntu 22.04, which has no ROS 2 Jazzy apt packages, and its Python 3.10
# is below onnxruntime 1.32's floor. Jazzy needs Ubuntu 24.04, so the container is 24.04 with ROS from
# apt; the GPU comes in through the NVIDIA container runtime (JetPack's CUDA, cuDNN and TensorRT are
# mounted from the host by `--runtime nvidia`), and onnxruntime-gpu is NVIDIA's aarch64 wheel for the
# installed JetPack (PyPI has none for aarch64): put it in the build context as ONNXRUNTIME_WHEEL.
#
# Build and run on the Jetson (from the repository's root):
#   docker build -f docker/jetson.Dockerfile --build-arg ONNXRUNTIME_WHEEL=onnxruntime_gpu-<ver>-cp312-cp312-linux_aarch64.whl -t radarpose .
#   docker run --rm -it --runtime nvidia --network host --device /dev/ttyACM0 radarpose \
#       ros2 launch radarpose_ros pipeline.launch.py
#   # and pose_inference's providers: [tensorrt, cuda, cpu], tensorrt_engine_cache: /cache (a volume)
#
# Checked here: nothing of this file was built or run (the development machines are x86_64 without a
# GPU or Docker). Not checked: the colcon command below as written (README, "Real ROS installs", gives
# the one in use), NVIDIA's wheel for your JetPack, that its CUDA/TensorRT versions match the host's,
# and the TensorRT provider's engine build (the node falls back to CPU, with one log line, when a
# provider cannot be used). pose_inference passes tensorrt_engine_cache and tensorrt_fp16 to the
# provider (test_pose_model.py checks the options it builds).
FROM ros:jazzy-ros-base

ARG ONNXRUNTIME_WHEEL=""
ENV PIP_BREAK_SYSTEM_PACKAGES=1 DEBIAN_FRONTEND=noninteractive
RUN apt-get update && apt-get install -y --no-install-recommends \
        python3-pip python3-colcon-common-extensions python3-numpy python3-scipy python3-yaml python3-serial \
    && rm -rf /var/lib/apt/lists/*

COPY . /ws/src/radarpose_ros
RUN if [ -n "$ONNXRUNTIME_WHEEL" ]; then pip install /ws/src/radarpose_ros/$ONNXRUNTIME_WHEEL; \
    else pip install onnxruntime==1.32.0; fi \
    && pip install rosbags==0.11.9 mcap==1.6.0

WORKDIR /ws
RUN . /opt/ros/jazzy/setup.sh \
    && colcon build --base-paths src/radarpose_ros src/radarpose_ros/msg_defs --cmake-args -DBUILD_TESTING=OFF

RUN printf '#!/bin/bash\nsource /opt/ros/jazzy/setup.bash\nsource /ws/install/setup.bash\nexec "$@"\n' \
        > /entrypoint.sh && chmod +x /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["ros2", "launch", "radarpose_ros", "pipeline.launch.py"]
