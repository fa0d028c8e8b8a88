"""YOLOv8 / YOLO11 pose models exported to ONNX, decoded without ultralytics. No ROS import.

Input: an RGB image letterboxed to 640 x 640 (aspect ratio kept, padded with
grey 114), scaled to [0, 1], NCHW float32. Output, one of the two exports:

- **raw** ``(1, 56, N)`` (N = 8400 for 640 x 640): per anchor the box centre
  and size (cx, cy, w, h, input pixels), the person score, then 17 COCO
  keypoints as (x, y, confidence); decoded here with a score threshold and
  greedy NMS;
- **end-to-end** ``(1, 300, 57)`` (``export(nms=True)``): per row the box
  corners (x1, y1, x2, y2), the score, the class, then the 17 keypoints.

Keypoints are taken back from the letterbox to pixels of the original image.
COCO-17 maps to the study's 13 joints with the nose as the head.

Exporting a model (on any machine with ultralytics; not needed here)::

    yolo export model=yolov8n-pose.pt format=onnx imgsz=640          # raw (1, 56, 8400)
    yolo export model=yolo11n-pose.pt format=onnx imgsz=640 nms=True # end-to-end (1, 300, 57)
"""
from __future__ import annotations

import dataclasses

import numpy as np

from radarpose_ros.core.errors import RadarposeError
from radarpose_ros.core.pose.skeleton import JOINT_NAMES

INPUT_SIZE = 640
PAD_VALUE = 114
COCO_KEYPOINTS = ("nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder", "right_shoulder",
                  "left_elbow", "right_elbow", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_knee",
                  "right_knee", "left_ankle", "right_ankle")
# Our joint j is COCO keypoint STUDY13_FROM_COCO[j] (the nose stands for the head).
STUDY13_FROM_COCO = tuple(COCO_KEYPOINTS.index("nose" if name == "head" else name) for name in JOINT_NAMES)


class KeypointModelError(RadarposeError, ValueError):
    """The camera's keypoint model (YOLO-pose) cannot be used: missing, not ONNX, wrong input or output shape.
    (The radar skeleton CNN's is ``core.pose.model.ModelError``.)"""


@dataclasses.dataclass(frozen=True)
class Letterbox:
    """How an image was fitted into the square input: input = original * scale + (pad_x, pad_y)."""

    scale: float
    pad_x: float
    pad_y: float

    def to_original(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates in the letterboxed network input -> in the original image (same shapes)."""
        return (x - self.pad_x) / self.scale, (y - self.pad_y) / self.scale


def letterbox(rgb: np.ndarray, size: int = INPUT_SIZE) -> tuple[np.ndarray, Letterbox]:
    """An HxWx3 uint8 RGB image -> (1, 3, size, size) float32 in [0, 1], and the transform used.

    Resizing is nearest-neighbour on a precomputed index (no OpenCV needed);
    the padding is split evenly on both sides, as ultralytics does.
    """
    if rgb.ndim != 3 or rgb.shape[2] != 3:
        raise ValueError(f"expected an HxWx3 RGB image, got shape {rgb.shape}")
    h, w = rgb.shape[:2]
    scale = min(size / h, size / w)
    new_h, new_w = max(1, int(round(h * scale))), max(1, int(round(w * scale)))
    rows = np.minimum(((np.arange(new_h) + 0.5) / scale).astype(np.int64), h - 1)
    cols = np.minimum(((np.arange(new_w) + 0.5) / scale).astype(np.int64), w - 1)
    canvas = np.full((size, size, 3), PAD_VALUE, dtype=np.uint8)
    top, left = (size - new_h) // 2, (size - new_w) // 2
    canvas[top:top + new_h, left:left + new_w] = rgb[rows[:, None], cols[None, :]]
    tensor = (canvas.transpose(2, 0, 1)[None].astype(np.float32)) / 255.0
    return tensor, Letterbox(scale, float(left), float(top))


@dataclasses.dataclass
class PersonDetection:
    box: np.ndarray        # [4] x1, y1, x2, y2 in original pixels
    score: float
    keypoints: np.ndarray  # [17, 3] x, y (original pixels), confidence


def _iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    x1 = np.maximum(box[0], boxes[:, 0])
    y1 = np.maximum(box[1], boxes[:, 1])
    x2 = np.minimum(box[2], boxes[:, 2])
    y2 = np.minimum(box[3], boxes[:, 3])
    inter = np.clip(x2 - x1, 0, None) * np.clip(y2 - y1, 0, None)
    area = (box[2] - box[0]) * (box[3] - box[1])
    areas = (boxes[:, 2] - boxes[:, 0]) * (boxes[:, 3] - boxes[:, 1])
    return inter / np.maximum(area + areas - inter, 1e-9)


def nms(boxes: np.ndarray, scores: np.ndarray, iou_threshold: float) -> np.ndarray:
    """Indices kept by greedy non-maximum suppression, best first."""
    order = np.argsort(-scores)
    keep = []
    while order.size:
        best = order[0]
        keep.append(best)
        order = order[1:][_iou(boxes[best], boxes[order[1:]]) < iou_threshold]
    return np.array(keep, dtype=np.int64)


def decode(output: np.ndarray, box: Letterbox, score_threshold: float = 0.25,
           iou_threshold: float = 0.45) -> list[PersonDetection]:
    """People in one model output (raw or end-to-end layout, see the module docstring), best first."""
    output = np.asarray(output, dtype=np.float32)
    if output.ndim == 3 and output.shape[0] == 1 and output.shape[1] == 56:
        rows = output[0].T  # [N, 56]
        keep = rows[:, 4] >= score_threshold
        rows = rows[keep]
        cx, cy, w, h = rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3]
        boxes = np.stack([cx - w / 2, cy - h / 2, cx + w / 2, cy + h / 2], axis=1)
        rows = rows[nms(boxes, rows[:, 4], iou_threshold)] if len(rows) else rows
        boxes = np.stack([rows[:, 0] - rows[:, 2] / 2, rows[:, 1] - rows[:, 3] / 2, rows[:, 0] + rows[:, 2] / 2,
                          rows[:, 1] + rows[:, 3] / 2], axis=1)
        scores, keypoints = rows[:, 4], rows[:, 5:56]
    elif output.ndim == 3 and output.shape[0] == 1 and output.shape[2] == 57:
        rows = output[0]
        rows = rows[rows[:, 4] >= score_threshold]
        rows = rows[np.argsort(-rows[:, 4])]
        boxes, scores, keypoints = rows[:, 0:4], rows[:, 4], rows[:, 6:57]
    else:
        raise KeypointModelError(f"model output of shape {output.shape} is neither (1, 56, N) nor (1, N, 57)")
    people = []
    for b, s, k in zip(boxes, scores, keypoints.reshape(-1, 17, 3)):
        x, y = box.to_original(k[:, 0], k[:, 1])
        bx, by = box.to_original(b[[0, 2]], b[[1, 3]])
        people.append(PersonDetection(np.array([bx[0], by[0], bx[1], by[1]]), float(s),
                                      np.stack([x, y, k[:, 2]], axis=1)))
    return people


def study13_keypoints(keypoints: np.ndarray) -> np.ndarray:
    """[17, 3] COCO (x, y, confidence) -> [13, 3] in our joint order."""
    return np.asarray(keypoints)[list(STUDY13_FROM_COCO)]


class YoloPoseDetector:
    """An onnxruntime session of a YOLO-pose ONNX export; ``detect(rgb)`` -> people, best first."""

    def __init__(self, path: str, score_threshold: float = 0.25, iou_threshold: float = 0.45,
                 providers: tuple[str, ...] = ("CPUExecutionProvider",)):
        import os

        import onnxruntime

        if not path or not os.path.isfile(path):
            raise KeypointModelError(f"keypoint model {path or '(none)'}: file not found")
        try:
            options = onnxruntime.SessionOptions()
            options.intra_op_num_threads = 1
            self.session = onnxruntime.InferenceSession(path, options, providers=list(providers))
        except Exception as error:  # onnxruntime raises its own exception types for bad files
            raise KeypointModelError(f"keypoint model {path}: not a loadable ONNX model ({error})") from None
        inputs, outputs = self.session.get_inputs(), self.session.get_outputs()
        if len(inputs) != 1 or len(inputs[0].shape) != 4:
            raise KeypointModelError(f"keypoint model {path}: expected one NCHW image input, got "
                                 f"{[(i.name, i.shape) for i in inputs]}")
        shape = outputs[0].shape
        ok = len(shape) == 3 and (shape[1] == 56 or shape[2] == 57)
        if not ok:
            raise KeypointModelError(f"keypoint model {path}: output {outputs[0].name} has shape {tuple(shape)}; a YOLO pose "
                                 "export gives (1, 56, 8400) or (1, 300, 57)")
        self.input_name = inputs[0].name
        size = inputs[0].shape[2]
        self.size = size if isinstance(size, int) else INPUT_SIZE
        self.score_threshold = score_threshold
        self.iou_threshold = iou_threshold

    def detect(self, rgb: np.ndarray) -> list[PersonDetection]:
        """The people in one RGB image [H, W, 3] uint8: boxes and 17 COCO keypoints in its pixels, after
        the score threshold and non-maximum suppression."""
        tensor, box = letterbox(rgb, self.size)
        output = self.session.run(None, {self.input_name: tensor})[0]
        return decode(output, box, self.score_threshold, self.iou_threshold)
