"""End to end: render with the simulator's dataset mode, train, export Darknet files, evaluate.

    python -m models.training.pipeline --out /tmp/run1 --train-seeds 1-200 --val-seeds 1001-1030 --epochs 20

Run again with the same --out to resume: rendered chunks are kept, training continues from
models/training/checkpoints/<name of OUT>/last.pt (raise --epochs to train longer). `--ship models/yolo` copies the exported files
and writes models/yolo/metrics.json. `--deploy-input-size 416` ships the cfg at a 416 input while training stays at
--input-size (the same weights run at any multiple of 32: Darknet anchors are in input pixels); with
--eval-only it rewrites OUT/apple.cfg, and `--training-report` carries the training facts of an earlier report
(e.g. the shipped metrics.json) into the new one. Evaluation runs the exported files through OpenCV's Darknet importer,
the same path as the C++ detector: on the validation trees (never trained on) and on the real images under
shared/data/real_eval/add256 (evaluation only).
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import shutil
import sys
import time
from typing import Sequence

from .render import DEFAULT_SCENE, REPO_ROOT, RenderError, parse_seed_range, render_seeds

DEFAULT_REAL = REPO_ROOT.parent / "shared" / "data" / "real_eval" / "add256"
# What a training call knows and an --eval-only call does not (see --training-report).
TRAINING_FACTS = ("command", "epochs", "render_seconds", "train_seconds_this_call", "train_seconds_total", "machine",
                  "train")


def main(argv: Sequence[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=pathlib.Path, required=True, help="run folder (data, checkpoints, model, report)")
    ap.add_argument("--train-seeds", default="1-200", help="tree seeds to train on, e.g. 1-200")
    ap.add_argument("--val-seeds", default="1001-1030", help="tree seeds for validation (disjoint from training)")
    ap.add_argument("--images-per-tree", type=int, default=10)
    ap.add_argument("--scene", type=pathlib.Path, default=DEFAULT_SCENE)
    ap.add_argument("--sim", type=pathlib.Path, help="coharvest_sim binary (default: newest build/*/bin/coharvest_sim)")
    ap.add_argument("--render-jobs", type=int, default=1)
    ap.add_argument("--epochs", type=int, default=20)
    ap.add_argument("--batch-size", type=int, default=16)
    ap.add_argument("--lr", type=float, default=2e-3)
    ap.add_argument("--width", type=float, default=0.25)
    ap.add_argument("--input-size", type=int, default=320, help="training input size")
    ap.add_argument("--deploy-input-size", type=int,
                    help="input size written into the exported/evaluated apple.cfg (default: the training input size; "
                         "with --eval-only: the cfg's as it is); metrics and GFLOPs are at this size")
    ap.add_argument("--two-heads", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--real-eval", type=pathlib.Path, default=DEFAULT_REAL,
                    help="real images for evaluation only (ADD256 layout: images/, labels/, splits/)")
    ap.add_argument("--checkpoints", type=pathlib.Path,
                    help="checkpoint folder (default models/training/checkpoints/<name of OUT>, gitignored)")
    ap.add_argument("--stop-after", type=int, help="train at most this many epochs in this call, then evaluate")
    ap.add_argument("--render-only", action="store_true")
    ap.add_argument("--eval-only", action="store_true", help="skip training; evaluate OUT/apple.cfg/.weights")
    ap.add_argument("--training-report", type=pathlib.Path,
                    help="with --eval-only: a report (metrics.json) of the run that trained these weights; its training "
                         "facts (command, epochs, seconds, data) replace this call's, the evaluation is this call's")
    ap.add_argument("--ship", type=pathlib.Path, help="copy apple.cfg/.weights and metrics.json there")
    args = ap.parse_args(argv)
    os.nice(10)  # the CPUs are shared with compilers

    train_seeds = parse_seed_range(args.train_seeds)
    val_seeds = parse_seed_range(args.val_seeds)
    overlap = sorted(set(train_seeds) & set(val_seeds))
    if args.deploy_input_size is not None and (args.deploy_input_size % 32 or args.deploy_input_size < 64):
        print(f"pipeline: --deploy-input-size {args.deploy_input_size}: must be a multiple of 32 (the largest stride) "
              "and at least 64, e.g. 416", file=sys.stderr)
        return 2
    if args.training_report is not None and not args.eval_only:
        print("pipeline: --training-report only goes with --eval-only (a training call writes its own facts)",
              file=sys.stderr)
        return 2
    training_report = None
    if args.training_report is not None:
        try:
            training_report = json.loads(args.training_report.read_text())
        except (OSError, json.JSONDecodeError) as e:
            print(f"pipeline: --training-report {args.training_report}: cannot read it as JSON: {e}", file=sys.stderr)
            return 2
        missing = [k for k in TRAINING_FACTS if k not in training_report and k != "train_seconds_total"]
        if missing:
            print(f"pipeline: --training-report {args.training_report}: no field(s) {missing}; give the metrics.json "
                  "the training run wrote", file=sys.stderr)
            return 2
    if overlap:
        print(f"pipeline: --train-seeds and --val-seeds share trees {overlap[:10]}: validation must be unseen",
              file=sys.stderr)
        return 2
    t0 = time.time()
    try:
        train_dirs = render_seeds(train_seeds, args.out / "data" / "train", args.images_per_tree, args.scene, args.sim,
                                  args.render_jobs)
        val_dirs = render_seeds(val_seeds, args.out / "data" / "val", args.images_per_tree, args.scene, args.sim,
                                args.render_jobs)
    except RenderError as e:
        print(f"pipeline: cannot render the dataset: {e}", file=sys.stderr)
        return 1
    render_s = time.time() - t0
    if args.render_only:
        print(f"rendered in {render_s:.0f} s")
        return 0

    # Imported here so that rendering alone needs neither torch nor OpenCV's Python bindings.
    from .darknet_export import export
    from .evaluate import OpenCvDetector, evaluate_opencv, metrics_by_group, sim_lighting
    from .dataset import load_yolo_dir
    from .model import ModelConfig, count_flops
    from .train import TrainConfig, fit_dataset_anchors, load_many, train

    train_samples, val_samples = load_many(train_dirs), load_many(val_dirs)
    n_train_boxes = sum(len(s.boxes) for s in train_samples)
    n_val_boxes = sum(len(s.boxes) for s in val_samples)
    print(f"train: {len(train_samples)} images, {n_train_boxes} apples; val: {len(val_samples)} images, "
          f"{n_val_boxes} apples")
    heads = 2 if args.two_heads else 3
    cfg = TrainConfig(epochs=args.epochs, batch_size=args.batch_size, lr=args.lr, seed=args.seed,
                      threads=args.threads)
    train_s = 0.0
    if not args.eval_only:
        anchors, cover, n = fit_dataset_anchors(train_samples, args.input_size, heads, args.seed)
        print(f"anchors fitted to {n} boxes: {anchors} (mean best IoU {cover:.3f})")
        model_cfg = ModelConfig(width_multiple=args.width, input_size=args.input_size, three_heads=heads == 3,
                                anchors=anchors)
        ckpt_dir = args.checkpoints or REPO_ROOT / "models" / "training" / "checkpoints" / args.out.resolve().name
        last = ckpt_dir / "last.pt"
        if last.is_file():
            print(f"resuming from {last}")
        t1 = time.time()
        model, history = train(train_samples, val_samples, model_cfg, cfg, args.out,
                               resume=last if last.is_file() else None, checkpoint_dir=ckpt_dir,
                               stop_after=args.stop_after)
        train_s = time.time() - t1
        export(model, args.out, images_seen=cfg.epochs * len(train_samples))
    cfg_path, weights_path = args.out / "apple.cfg", args.out / "apple.weights"
    from .darknet_export import cfg_trained_input_size, parse_cfg_model_config, set_cfg_input_size
    if not cfg_path.is_file():
        print(f"pipeline: {cfg_path} not found (--eval-only evaluates OUT/apple.cfg and apple.weights)", file=sys.stderr)
        return 2
    if args.deploy_input_size is not None:
        try:
            set_cfg_input_size(cfg_path, args.deploy_input_size)
        except ValueError as e:
            print(f"pipeline: --deploy-input-size {args.deploy_input_size}: {e}", file=sys.stderr)
            return 2
    model_cfg = parse_cfg_model_config(cfg_path)

    det = OpenCvDetector(cfg_path, weights_path, model_cfg.input_size, threads=1)
    report: dict = {"command": "python -m models.training.pipeline " + " ".join(sys.argv[1:] if argv is None else argv),
                    "model": model_cfg.to_dict(), "trained_input_size": cfg_trained_input_size(cfg_path),
                    "gflops": count_flops(model_cfg),
                    "weights_bytes": weights_path.stat().st_size,
                    "train": {"seeds": args.train_seeds, "images": len(train_samples), "apples": n_train_boxes},
                    "val": {"seeds": args.val_seeds, "images": len(val_samples), "apples": n_val_boxes},
                    "epochs": cfg.epochs, "render_seconds": render_s, "train_seconds_this_call": train_s,
                    "machine": f"{platform.machine()} {os.cpu_count()} CPUs, torch threads {cfg.threads}"}
    hist_file = args.out / "history.json"
    if hist_file.is_file():
        hist = json.loads(hist_file.read_text())
        report["train_seconds_total"] = sum(h["seconds"] for h in hist)
    if training_report is not None:
        # The weights were trained by another call: keep its facts rather than this call's zeros.
        report["evaluation_command"] = report["command"]
        for k in TRAINING_FACTS:
            if k in training_report:
                report[k] = training_report[k]
        report["merged_from"] = (f"training facts ({', '.join(k for k in TRAINING_FACTS if k in training_report)}) "
                                 f"from {args.training_report}; model, gflops and every evaluation figure from "
                                 "evaluation_command")
    m, preds = evaluate_opencv(det, val_samples, progress=True)
    report["sim_unseen_seeds"] = m.to_dict()
    report["sim_unseen_seeds_by_lighting"] = metrics_by_group(preds, val_samples, sim_lighting(val_samples))
    print(f"unseen simulator seeds: {m.line()}")
    for k, v in report["sim_unseen_seeds_by_lighting"].items():
        print(f"  {k:10s} P={v['precision']:.3f} R={v['recall']:.3f} mAP50={v['ap50']:.3f} meanIoU={v['mean_iou']:.3f}")
    if args.real_eval and (args.real_eval / "images").is_dir():
        split = args.real_eval / "splits" / "test.txt"
        if split.is_file():
            m, _ = evaluate_opencv(det, load_yolo_dir(args.real_eval, split), progress=True)
            report["real_add256_test"] = m.to_dict()
            print(f"real (ADD256 test split): {m.line()}")
        m, _ = evaluate_opencv(det, load_yolo_dir(args.real_eval), progress=True)
        report["real_add256_all"] = m.to_dict()
        print(f"real (ADD256, all 1139): {m.line()}")
    else:
        print(f"no real images at {args.real_eval}: real-image figures skipped")
    (args.out / "report.json").write_text(json.dumps(report, indent=1))
    print(f"report: {args.out / 'report.json'}")
    if args.ship:
        args.ship.mkdir(parents=True, exist_ok=True)
        shutil.copy2(cfg_path, args.ship / "apple.cfg")
        shutil.copy2(weights_path, args.ship / "apple.weights")
        (args.ship / "metrics.json").write_text(json.dumps(report, indent=1))
        print(f"shipped to {args.ship}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
