"""How hard is a held-out split? MARS's own CNN, trained and scored on it, as a yardstick.

    .venv/bin/python tools/mars_baseline.py --bag /tmp/mars/s1 --bag /tmp/mars/s3 --bag /tmp/mars/s4 \
        [--seeds 3] [--epochs 150] [--json OUT]

The issue gives one figure for the evaluation our MARS model will face (other
MARS recordings of the same subjects): MARS's CNN architecture trained on
exactly the data in ../shared/data/mars scores about 17 cm MPJPE there. This
script trains that architecture (An and Ogras, MARS, 2021: the layers, optimiser,
loss, batch size and epochs of the authors' published model; input one frame's
64 points as an 8 x 8 map of x, y, z, Doppler, intensity) on each of our
held-out splits and scores it on the held-out part. A split on which it scores
about 17 cm is about as hard as that evaluation; one on which it scores much
less flatters every model scored on it by about as much.

Splits (`radarpose train`'s own ``split``):

- ``per-movement``: the last 20 % of every movement (``--test-fraction 0.2
  --stretch-gap 5``), the estimate docs/models.md reports for the shipped model;
- ``per-recording``: the last 20 % of each subject's recording (two whole
  movements never trained on).

Not what MARS did in one respect: the map is ours (the 64 strongest points,
sorted, normalised per channel), not MARS's own point order; no early stopping,
as MARS (150 epochs, the validation part only watched). Needs PyTorch
(``pip install torch==2.13.0``).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from radarpose_ros.core.pose.features import FeatureSpec  # noqa: E402
from radarpose_ros.core.pose.metrics import mae, mpjpe  # noqa: E402
from radarpose_ros.offline.dataset import Dataset, dataset_from_bag  # noqa: E402
from radarpose_ros.training.train import split  # noqa: E402

SPLITS = {"per-movement": dict(test_fraction=0.2, stretch_gap_s=5.0),
          "per-recording": dict(test_fraction=0.2, stretch_gap_s=0.0)}


def mars_cnn(channels: int, outputs: int):
    """MARS's network: two 3 x 3 convolutions (16, 32; ReLU, dropout 0.3), batch norm, dense 512 (ReLU,
    batch norm, dropout 0.4), a linear output. Keras's batch-norm momentum 0.95 is PyTorch's 0.05."""
    import torch.nn as nn
    return nn.Sequential(
        nn.Conv2d(channels, 16, 3, padding=1), nn.ReLU(), nn.Dropout(0.3),
        nn.Conv2d(16, 32, 3, padding=1), nn.ReLU(), nn.Dropout(0.3),
        nn.BatchNorm2d(32, momentum=0.05, eps=1e-3), nn.Flatten(),
        nn.Linear(32 * 8 * 8, 512), nn.ReLU(), nn.BatchNorm1d(512, momentum=0.05, eps=1e-3), nn.Dropout(0.4),
        nn.Linear(512, outputs))


def train_and_score(data: Dataset, train: np.ndarray, test: np.ndarray, epochs: int, seed: int) -> np.ndarray:
    """Predicted joints [len(test), 13, 3] of a MARS CNN trained on ``train`` (Adam 1e-3, beta1 0.5, MSE, batch
    128). Joints are regressed in metres, as MARS does; features normalised with the training statistics."""
    import torch
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    mean = data.features[train].mean(axis=(0, 2, 3), keepdims=True)
    std = data.features[train].std(axis=(0, 2, 3), keepdims=True) + 1e-6
    x = torch.from_numpy(((data.features - mean) / std).astype(np.float32))
    y = torch.from_numpy(data.joints.reshape(len(data), -1).astype(np.float32))
    model = mars_cnn(x.shape[1], y.shape[1])
    optimiser = torch.optim.Adam(model.parameters(), lr=1e-3, betas=(0.5, 0.999))
    loss_fn = torch.nn.MSELoss()
    for _ in range(epochs):
        model.train()
        order = rng.permutation(train)
        for start in range(0, len(order), 128):
            batch = torch.from_numpy(order[start:start + 128])
            if len(batch) < 2:
                continue  # batch norm needs two samples
            optimiser.zero_grad()
            loss = loss_fn(model(x[batch]), y[batch])
            loss.backward()
            optimiser.step()
    model.eval()
    with torch.no_grad():
        return model(x[torch.from_numpy(test)]).numpy().reshape(len(test), -1, 3)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--bag", action="append", required=True, help="an `radarpose import-mars` bag (one subject)")
    parser.add_argument("--seeds", type=int, default=3, help="networks trained per split (the mean is reported)")
    parser.add_argument("--epochs", type=int, default=150)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    import torch
    torch.set_num_threads(1)
    spec = FeatureSpec(points=64, side=8, channels=("x", "y", "z", "velocity", "intensity"))
    data = Dataset.concatenate([dataset_from_bag(bag, spec, group=i) for i, bag in enumerate(args.bag)])
    results = {}
    for name, options in SPLITS.items():
        train, _, test = split(data, 0.2, **options)
        truth, valid = data.joints[test], data.valid[test]
        runs = []
        for seed in range(args.seeds):
            start = time.perf_counter()
            predicted = train_and_score(data, train, test, args.epochs, seed)
            runs.append({"seed": seed, "mpjpe_m": mpjpe(predicted, truth, valid), "mae_m": mae(predicted, truth, valid),
                         "by_group": {str(int(g)): mpjpe(predicted[k], truth[k], valid[k])
                                      for g in np.unique(data.groups[test]) for k in [data.groups[test] == g]},
                         "seconds": time.perf_counter() - start})
            print(f"{name} seed {seed}: MPJPE {100 * runs[-1]['mpjpe_m']:.2f} cm, MAE {100 * runs[-1]['mae_m']:.2f} cm "
                  f"({runs[-1]['seconds']:.0f} s)", flush=True)
        results[name] = {"train_frames": int(len(train)), "test_frames": int(len(test)), "runs": runs,
                         "mpjpe_m": float(np.mean([r["mpjpe_m"] for r in runs])),
                         "mae_m": float(np.mean([r["mae_m"] for r in runs]))}
        print(f"{name}: {len(train)} training frames, {len(test)} held out: mean MPJPE "
              f"{100 * results[name]['mpjpe_m']:.2f} cm, MAE {100 * results[name]['mae_m']:.2f} cm", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
