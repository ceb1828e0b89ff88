"""Train the learned baseline: a small CMU-Liquid-style liquid-segmentation U-Net, on the CPU.

Data: a split rendered by ``geolevel synth`` (see README.md beside this file for the recipe);
per annotated container, the crop of its pose-projected silhouette box (the crop contract of
`geolevel.baselines.learned`, the same code the runner uses), and as target the pixels of its
visible mask on or below its ground-truth contact line (`geolevel.baselines.learned.liquid_target`;
the renderer writes no liquid-body mask). The last scene folder is held apart to monitor loss
and IoU; no other data is read, and never a test split.

Output: ``liquid_seg.onnx`` (opset 17, dynamic batch, sigmoid in the graph) and
``liquid_seg.json`` (the data recipe, epochs, time, input contract, monitor figures).

    python baselines/learned/train_liquid_seg.py out/train_render --split train --epochs 80

torch is needed here only (not by the geolevel package).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from geolevel.baselines.learned import CROP_MARGIN, crop_image, liquid_target
from geolevel.dataset import Dataset
from geolevel.projection import silhouette_polygon

HERE = Path(__file__).resolve().parent

#: Containers with fewer visible pixels than this (at the render's size) teach nothing.
MIN_VISIBLE_PX = 300


def collect(root, split):
    """Images and per-instance (image index, outline box, target) from a rendered split."""
    ds = Dataset(root)
    images, items, scenes = [], [], []
    for frame in ds.frames(split):
        k_img = len(images)
        images.append(frame.rgb)
        for inst in frame.instances:
            t = inst.truth
            if t is None:
                continue
            visib = frame.load_mask("mask_visib", inst.gt_idx)
            if visib is None or visib.sum() < MIN_VISIBLE_PX:
                continue
            line = t.contact_line if t.contact_line is not None else np.zeros((0, 2))
            if t.height > 0 and len(line) < 2:
                continue  # liquid without a line to derive its pixels from: an ambiguous target
            outline = silhouette_polygon(frame.camera, inst.camera_from_container, inst.container)
            if len(outline) < 3:
                continue
            target = liquid_target(visib, line) if t.height > 0 else np.zeros_like(visib)
            items.append((k_img, outline.min(axis=0), outline.max(axis=0), target))
            scenes.append(frame.scene)
    return images, items, scenes


def jitter_box(lo, hi, rng, train):
    """A crop box as `crop_box` makes it, with the margin and centre jittered for training."""
    margin = CROP_MARGIN + (rng.uniform(-0.05, 0.07) if train else 0.0)
    shift = (rng.uniform(-0.03, 0.03, size=2) if train else np.zeros(2)) * (hi - lo)
    grow = margin * (hi - lo)
    x0, y0 = np.floor(lo - grow + shift).astype(int)
    x1, y1 = np.ceil(hi + grow + shift).astype(int) + 1
    return int(x0), int(y0), int(x1), int(y1)


def sample(images, item, size, rng, train):
    import cv2

    k_img, lo, hi, target = item
    box = jitter_box(lo, hi, rng, train)
    x = crop_image(images[k_img], box, size)
    y = crop_image(target.astype(np.float32), box, size)[..., 0]
    if train:
        if rng.random() < 0.5:
            x, y = x[:, ::-1], y[:, ::-1]
        gain = rng.uniform(0.8, 1.2, size=3).astype(np.float32)
        x = np.clip(x * gain + rng.uniform(-0.08, 0.08), 0, 1) ** rng.uniform(0.7, 1.4)
        if rng.random() < 0.4:
            x = cv2.GaussianBlur(np.ascontiguousarray(x), (0, 0), rng.uniform(0.4, 1.3))
        x = x + rng.normal(0, rng.uniform(0, 0.03), size=x.shape)
    return np.clip(x, 0, 1).astype(np.float32).transpose(2, 0, 1), np.ascontiguousarray(y, dtype=np.float32)


def build_model(widths):
    import torch
    from torch import nn

    def block(cin, cout, n=2):
        layers = []
        for k in range(n):
            layers += [nn.Conv2d(cin if k == 0 else cout, cout, 3, padding=1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)]
        return nn.Sequential(*layers)

    class TinyUNet(nn.Module):
        """Encoder of ``len(widths)`` levels (2 convs each), decoder of 1 conv per level, skips."""

        def __init__(self):
            super().__init__()
            self.down = nn.ModuleList([block(3 if k == 0 else widths[k - 1], w) for k, w in enumerate(widths)])
            self.up = nn.ModuleList([block(widths[k + 1] + widths[k], widths[k], n=1) for k in range(len(widths) - 1)])
            self.head = nn.Conv2d(widths[0], 1, 1)

        def forward(self, x):
            skips = []
            for k, d in enumerate(self.down):
                x = d(x if k == 0 else nn.functional.max_pool2d(x, 2))
                skips.append(x)
            for k in reversed(range(len(self.up))):
                x = nn.functional.interpolate(x, scale_factor=2.0, mode="nearest")
                x = self.up[k](torch.cat([x, skips[k]], dim=1))
            return self.head(x)

    return TinyUNet()


def batches(images, items, size, rng, train, batch):
    order = rng.permutation(len(items)) if train else np.arange(len(items))
    for s in range(0, len(order), batch):
        xs, ys = zip(*(sample(images, items[k], size, rng, train) for k in order[s:s + batch]))
        yield np.stack(xs), np.stack(ys)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("dataset", help="a dataset rendered by `geolevel synth`")
    p.add_argument("--split", default="train")
    p.add_argument("--epochs", type=int, default=80)
    p.add_argument("--size", type=int, default=96, help="crop side S")
    p.add_argument("--widths", type=int, nargs="+", default=[12, 24, 48, 64])
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--threads", type=int, default=2, help="torch threads (the machine is shared)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", default=str(HERE / "liquid_seg.onnx"))
    p.add_argument("--recipe", default="", help="the `geolevel synth` command that rendered the data, for the card")
    args = p.parse_args(argv)

    import torch

    torch.set_num_threads(args.threads)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    t_start = time.perf_counter()
    images, items, scenes = collect(args.dataset, args.split)
    held_scene = sorted(set(scenes))[-1]
    train = [it for it, sc in zip(items, scenes) if sc != held_scene]
    held = [it for it, sc in zip(items, scenes) if sc == held_scene]
    n_liquid = sum(1 for it in train if it[3].any())
    print(f"data: {len(images)} images, {len(train)} train crops ({n_liquid} with liquid), {len(held)} monitor crops (scene {held_scene}); "
          f"{time.perf_counter() - t_start:.0f} s", flush=True)

    model = build_model(args.widths)
    n_params = sum(p.numel() for p in model.parameters())
    opt = torch.optim.AdamW(model.parameters(), lr=args.lr, weight_decay=1e-4)
    steps = args.epochs * int(np.ceil(len(train) / args.batch))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=args.lr, total_steps=steps, pct_start=0.15)
    bce = torch.nn.BCEWithLogitsLoss()

    def loss_fn(logits, y):
        prob = torch.sigmoid(logits)[:, 0]
        inter = (prob * y).sum(dim=(1, 2))
        dice = 1 - (2 * inter + 1) / (prob.sum(dim=(1, 2)) + y.sum(dim=(1, 2)) + 1)
        return bce(logits[:, 0], y) + dice.mean()

    history = []
    t_train = time.perf_counter()
    for epoch in range(1, args.epochs + 1):
        model.train()
        tot, n = 0.0, 0
        for x, y in batches(images, train, args.size, rng, True, args.batch):
            x, y = torch.from_numpy(x), torch.from_numpy(y)
            loss = loss_fn(model(x), y)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            tot, n = tot + float(loss.detach()) * len(x), n + len(x)
        model.eval()
        inter = union = vloss = 0.0
        with torch.no_grad():
            for x, y in batches(images, held, args.size, rng, False, 64):
                x, y = torch.from_numpy(x), torch.from_numpy(y)
                logits = model(x)
                vloss += float(loss_fn(logits, y)) * len(x)
                pred, gt = logits[:, 0] > 0, y > 0.5
                inter += float((pred & gt).sum())
                union += float((pred | gt).sum())
        rec = {"epoch": epoch, "train_loss": tot / n, "monitor_loss": vloss / max(1, len(held)),
               "monitor_iou": inter / max(1.0, union), "seconds": time.perf_counter() - t_train}
        history.append(rec)
        print(f"epoch {epoch:3d}/{args.epochs}  train loss {rec['train_loss']:.4f}  monitor loss {rec['monitor_loss']:.4f}  "
              f"monitor IoU {rec['monitor_iou']:.3f}  {rec['seconds']:.0f} s", flush=True)
    train_s = time.perf_counter() - t_train

    class WithSigmoid(torch.nn.Module):
        def __init__(self, net):
            super().__init__()
            self.net = net

        def forward(self, crops):
            return torch.sigmoid(self.net(crops))

    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    model.eval()
    torch.onnx.export(WithSigmoid(model), (torch.zeros(1, 3, args.size, args.size),), str(out), dynamo=False, opset_version=17,
                      input_names=["crops"], output_names=["liquid_prob"],
                      dynamic_axes={"crops": {0: "n"}, "liquid_prob": {0: "n"}})
    card = {
        "model": "TinyUNet (CMU-Liquid-style binary liquid segmentation of a container crop)",
        "onnx": out.name, "onnx_bytes": out.stat().st_size, "parameters": int(n_params), "widths": args.widths,
        "input": {"name": "crops", "shape": ["N", 3, args.size, args.size], "dtype": "float32",
                  "meaning": "RGB in 0..1, the container's pose-projected silhouette box grown by crop_margin per side, "
                             "resized to SxS without keeping aspect (geolevel.baselines.learned.crop_image)"},
        "output": {"name": "liquid_prob", "shape": ["N", 1, args.size, args.size], "meaning": "probability of liquid per crop pixel"},
        "crop_margin": CROP_MARGIN, "threshold": 0.5,
        "target": "pixels of mask_visib on or below the ground-truth contact line (geolevel.baselines.learned.liquid_target); "
                  "empty containers: no pixels",
        "data": {"dataset": str(args.dataset), "split": args.split, "recipe": args.recipe, "images": len(images),
                 "train_crops": len(train), "train_crops_with_liquid": n_liquid, "monitor_scene": held_scene, "monitor_crops": len(held),
                 "min_visible_px": MIN_VISIBLE_PX},
        "training": {"epochs": args.epochs, "batch": args.batch, "optimizer": "AdamW, one-cycle", "max_lr": args.lr,
                     "loss": "BCE + soft Dice", "augment": "box jitter, h-flip, per-channel gain, brightness, gamma, blur, noise",
                     "seed": args.seed, "torch": torch.__version__, "threads": args.threads, "seconds": round(train_s, 1),
                     "data_prep_seconds": round(t_train - t_start, 1), "final": history[-1]},
        "history": history,
    }
    out.with_suffix(".json").write_text(json.dumps(card, indent=1) + "\n")
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, {n_params} parameters) and {out.with_suffix('.json').name}; "
          f"training {train_s:.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
