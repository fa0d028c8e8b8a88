"""Model commands: train, ensemble."""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from radarpose_ros.cli.common import (
    CliError,
    add_feature_arguments,
    check_dataset_path,
    derived_channels,
    feature_spec,
    non_negative,
    positive,
    stored_channels,
    writable_folder,
)
from radarpose_ros.training import DROPOUT, HEADS, LEARNING_RATE, LR_SCHEDULES, WEIGHT_DECAY


def _train(args: argparse.Namespace) -> int:
    try:
        from radarpose_ros.training.train import TrainParams, read_checkpoint, train
    except ImportError as error:
        raise CliError(f"needs PyTorch and onnx (pip install torch==2.13.0 onnx): {error}") from None
    from radarpose_ros.offline.bags import BagError
    from radarpose_ros.offline.dataset import Dataset, dataset_from_bag

    try:
        # Before the data are read and the hours of training: an --out that cannot be written fails now.
        writable_folder(str(Path(args.out).parent), "--out")
        check_dataset_path(args.save_dataset)
        if args.init:
            read_checkpoint(args.init)  # and its input against the data's once they are read
        spec = feature_spec(args)
        held = (lambda part: part.with_features_dtype(np.float16)) if args.features_float16 else (lambda part: part)
        parts = [held(dataset_from_bag(bag, spec, group=i, max_slop_s=args.max_slop, window=args.window))
                 for i, bag in enumerate(args.bag or [])]
        for path in args.dataset or []:  # only the channels asked for, before the parts are combined
            part = Dataset.load(path)
            parts.append(held(part.with_channels(stored_channels(args, spec, part.kind, part.channels))))
        if not parts:
            raise ValueError("give at least one --bag or --dataset")
        dataset = Dataset.concatenate(parts)
        del parts  # the parts' arrays are copied into the dataset: free them before training
        extra = derived_channels(args, spec, dataset)
    except (BagError, ValueError, OSError) as error:
        raise CliError(str(error)) from None
    if args.save_dataset:
        dataset.save(args.save_dataset)
    params = TrainParams(epochs=args.epochs, seed=args.seed, progress=not args.no_progress,
                         augment_shift_m=args.augment_shift, augment_mirror=args.augment_mirror, centre=args.centre,
                         time_limit_s=args.time_limit * 60.0, lr_schedule=args.lr_schedule, extra_channels=extra,
                         context_s=args.context, head=args.head, weight_decay=args.weight_decay,
                         dropout=args.dropout, init=args.init or "", learning_rate=args.lr)
    try:
        report = train(dataset, args.out, params, test_groups=tuple(args.test_group or ()),
                       description=args.description, window=args.window, k_folds=args.folds,
                       test_fraction=args.test_fraction, stretch_gap_s=args.stretch_gap)
    except ValueError as error:
        raise CliError(str(error)) from None
    held = report["test"] or report["validation"]
    print(f"wrote {args.out}: {'test' if report['test'] else 'validation'} MPJPE {held['mpjpe_m'] * 100:.1f} cm, "
          f"MAE {held['mae_m'] * 100:.1f} cm over {held['frames']} frames ({report['epochs_run']} epochs)")
    if report.get("compaction"):
        from radarpose_ros.training.compact import CompactionReport

        print(f"compacted at export: {CompactionReport(**report['compaction']).summary()}")
    if "cross_validation" in report:
        cv = report["cross_validation"]
        print(f"{len(cv['folds'])}-fold cross-validation: MPJPE {cv['mpjpe_m_mean'] * 100:.1f} "
              f"+- {cv['mpjpe_m_std'] * 100:.1f} cm")
    return 0


def _ensemble(args: argparse.Namespace) -> int:
    try:
        import onnx

        from radarpose_ros.training.ensemble import combine
    except ImportError as error:
        raise CliError(f"needs onnx (pip install onnx): {error}") from None
    members = []
    for path in args.models:
        try:
            members.append(onnx.load(path))
        except Exception as error:  # onnx raises OSError, DecodeError and its own types
            raise CliError(f"{path}: not a loadable ONNX model ({error})")
    try:
        mirror = False if args.mirror is None else (args.mirror or True)
        combined = combine(members, mirror=mirror, description=args.description, smoothing=args.smoothing)
    except ValueError as error:
        raise CliError(str(error)) from None
    try:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        onnx.save(combined, args.out)
    except OSError as error:
        raise CliError(f"cannot write {args.out}: {error}")
    print(f"wrote {args.out}: {combined.doc_string.split(': ', 1)[1]}")
    return 0



def add_commands(commands) -> None:
    """This group's sub-commands on the ``radarpose`` parser."""
    tr = commands.add_parser("train", help="train the skeleton CNN to an ONNX model (needs PyTorch)",
                             description="Train the study's CNN on bags (clouds + ground-truth skeletons) or "
                                         "datasets (.npz), export ONNX with metadata and a training report.")
    tr.add_argument("--bag", action="append", help="a bag with /radar/points and /ground_truth/skeleton; each is "
                                                   "one group (recording)")
    tr.add_argument("--dataset", action="append", help="a dataset .npz (radarpose_ros.offline.dataset)")
    tr.add_argument("--out", required=True, help="the .onnx to write (report: <out>_report.json, plots)")
    tr.add_argument("--epochs", type=int, default=150)
    tr.add_argument("--test-group", type=int, action="append", help="hold this group out as the test set")
    tr.add_argument("--test-fraction", type=float, default=0.0,
                    help="also hold out the last fraction in time of every recording (or stretch) as test")
    tr.add_argument("--stretch-gap", type=float, default=0.0, metavar="SECONDS",
                    help="a recording whose stamps jump by more than this is separate stretches (MARS: its "
                         "movements); the held-out fractions then come from the end of every stretch")
    add_feature_arguments(tr, "made from --bag clouds")
    tr.add_argument("--max-slop", type=float, default=0.05, help="cloud-to-skeleton pairing tolerance, s")
    tr.add_argument("--save-dataset", help="also write the paired dataset as .npz")
    tr.add_argument("--folds", type=int, default=0, help="also run k-fold cross-validation (by group or time)")
    tr.add_argument("--window", type=int, default=1, help="superimpose this many consecutive clouds per sample")
    tr.add_argument("--augment-shift", type=float, default=0.0, help="random translation of samples, up to m")
    tr.add_argument("--time-limit", type=float, default=0.0,
                    help="minutes: stop after the epoch that passes this (the best epoch is exported)")
    tr.add_argument("--lr-schedule", default="plateau", choices=LR_SCHEDULES,
                    help="plateau: the study's (halve the rate when validation stops improving); cosine: anneal "
                         "it to 2 %% over --epochs or --time-limit, whichever ends first")
    tr.add_argument("--lr", type=positive, default=LEARNING_RATE, metavar="RATE",
                    help="the initial learning rate (Adam; default %(default)g): lower it to fine-tune a "
                         "trained --init checkpoint without undoing it")
    tr.add_argument("--context", type=float, default=0.0, metavar="SECONDS",
                    help="views: also give the network the views of the window that ended this long before each "
                         "sample's, from the same recording (e.g. 0.3: the 9 frames before a 9-frame window); "
                         "inference keeps the stream's recent windows for it")
    tr.add_argument("--head", default="dense", choices=HEADS,
                    help="views: dense (39 outputs from dense layers) or integral (each joint the expectation "
                         "over a map per view, docs/models.md)")
    tr.add_argument("--weight-decay", type=non_negative, default=WEIGHT_DECAY,
                    help="L2 penalty on the weights, added to the loss's gradient (Adam's weight_decay; default "
                         "%(default)g)")
    tr.add_argument("--dropout", type=non_negative, default=DROPOUT,
                    help="dropout rate of the dense head's layers, 0 to below 1 (default %(default)g)")
    tr.add_argument("--augment-mirror", action="store_true",
                    help="views: mirror half of every batch left-right (front view, joints y -> -y, left <-> right)")
    tr.add_argument("--centre", default="", choices=("", "xy", "xyz"),
                    help="these coordinates and the joints relative to each sample's mean point (the model stores "
                         "it and inference adds it back): xy keeps heights absolute")
    tr.add_argument("--init", metavar="CHECKPOINT",
                    help="start from the weights and normalisation of a checkpoint that train wrote "
                         "(<model>_checkpoint.npz, next to every model it exports): fine-tuning on new data")
    tr.add_argument("--features-float16", action="store_true",
                    help="hold the feature maps in memory as float16: half the memory (a 5-channel views sample 20 "
                         "instead of 40 kB), each value within 0.05 %% of the stored one; every batch is normalised in "
                         "float32 as before (docs/models.md, \"Memory\")")
    tr.add_argument("--description", default="", help="stored in the model's metadata")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--no-progress", action="store_true")
    tr.set_defaults(func=_train)

    ens = commands.add_parser("ensemble", help="average trained models (and their mirror images) in one ONNX model",
                              description="Combine models of `radarpose train` that share their input (features, "
                                          "normalisation) into one ONNX model whose output is the mean of the "
                                          "members' predictions, with --mirror also on the mirrored views "
                                          "(test-time augmentation). pose_inference and evaluate run it as any "
                                          "model.")
    ens.add_argument("models", nargs="+", help="member models (.onnx of radarpose train)")
    ens.add_argument("--out", required=True, help="the combined .onnx to write")
    ens.add_argument("--mirror", nargs="*", type=int, metavar="K",
                     help="views models: also average the predictions on the mirrored views, of every member, "
                          "or of members K ... only (0 is the first)")
    ens.add_argument("--description", default="", help="stored in the model's metadata")
    ens.add_argument("--smoothing", type=float, default=0.0,
                     help="the weight of the newest skeleton in the average over the stream that the model "
                          "recommends to pose_inference and evaluate (1: none; default: the members')")
    ens.set_defaults(func=_ensemble)

