#!/usr/bin/env python3
"""Generate magist3r's SALAD parity vectors (data/salad/) with the reference implementations.

    git clone https://github.com/serizba/salad /tmp/salad_ref
    git clone https://github.com/facebookresearch/dinov2 /tmp/dinov2_ref
    python3 scripts/make_salad_vectors.py --salad /tmp/salad_ref --dinov2 /tmp/dinov2_ref --out data/salad

Both checkouts are only imported, never modified. The SALAD files are loaded by path
(models/backbones/dinov2.py, models/aggregators/salad.py), as the MAGiSt3R authors' SaladWrapper
(ZoranGong/magist3r, magist3r/backbones.py) loads them, and the image path is that wrapper's:
bilinear resize to 322x322 with antialias, ImageNet mean and std, DINOv2 with the final norm, the
SALAD aggregator, L2 normalisation. Needs Python with torch and numpy (Debian 12: python3-torch
1.13, python3-numpy).

Stand-ins, none of which changes the math:
- torch.hub.load (the reference's DINOv2 class fetches 'facebookresearch/dinov2' from the network)
  returns a DinoVisionTransformer built from the local dinov2 checkout, with the arguments the hub
  entry `dinov2_vitb14` uses (interpolate_antialias=False, interpolate_offset=0.1, init_values=1.0,
  MemEffAttention blocks, no registers) and smaller sizes;
- torch 1.13 lacks F.scaled_dot_product_attention (torch 2.0), which DINOv2's attention calls; it
  is supplied as its definition, softmax(q k^T / sqrt(d)) v (no mask, no dropout in eval);
- xFormers is disabled (XFORMERS_DISABLED), so MemEffAttention takes the plain attention path.

What it writes (see data/salad/README.md):
  salad_state_dict.tsv     every tensor name and shape of the released architecture (DINOv2
                           ViT-B/14 backbone, SALAD aggregator with the sizes of the SALAD
                           release: 64 clusters of 128, token 256), as the checkpoints name them
  parity/dev.json          the small configuration and the cases
  parity/dev.safetensors   w.<name>: a small random SALAD with the released structure (every kind
                           of tensor, smaller sizes, every value perturbed); in.<case>.images and
                           out.<case>.*: the reference on three cases.

On a GPU (--device cuda, optionally --autocast bf16): the model is built and perturbed on the CPU
exactly as without it (the w.* weights do not depend on the device), then it and the inputs move
to the device for the forward passes (resize and normalisation included), whose outputs come back
as float32. --bench takes the same options, and --warmup N and --json FILE (the timings as one JSON
object).
"""
import argparse
import contextlib
import importlib.util
import json
import math
import os
import struct
import sys
from functools import partial

os.environ.setdefault("XFORMERS_DISABLED", "1")

import torch  # noqa: E402
import torch.nn.functional as F  # noqa: E402
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from reference_device import (bench_record, forward_context, install_cpu_autocast_shims,  # noqa: E402
                              resolve_device, timed_runs, to_cpu, write_json)

# The small configuration: every module of the released model, smaller sizes. The position
# embedding grid (img_size / patch = 4) differs from every case's token grid except case2's, so
# the bicubic interpolation with the 0.1 offset is exercised (up, non-square) and so is the
# shortcut that skips it.
CONFIG = {
    "img_size": 56,
    "patch_size": 14,
    "embed_dim": 32,
    "depth": 3,
    "num_heads": 2,
    "mlp_ratio": 4.0,
    "resolution": 322,
}
AGGREGATOR = {"num_clusters": 8, "cluster_dim": 16, "token_dim": 24}
NUM_TRAINABLE_BLOCKS = 2  # the reference runs the first blocks under no_grad; no effect on values
# The released architecture (salad's hubconf and the MAGiSt3R wrapper).
RELEASED_BACKBONE = {"img_size": 518, "patch_size": 14, "embed_dim": 768, "depth": 12, "num_heads": 12,
                     "mlp_ratio": 4.0}
RELEASED_AGGREGATOR = {"num_channels": 768, "num_clusters": 64, "cluster_dim": 128, "token_dim": 256}
RELEASED_BACKBONE_RESOLUTION = 322
MEAN = (0.485, 0.456, 0.406)
STD = (0.229, 0.224, 0.225)


def install_stand_ins():
    if not hasattr(F, "scaled_dot_product_attention"):
        def scaled_dot_product_attention(q, k, v, attn_mask=None, dropout_p=0.0, is_causal=False):
            assert attn_mask is None and not is_causal and dropout_p == 0.0
            scores = torch.matmul(q, k.transpose(-2, -1)) / math.sqrt(q.shape[-1])
            return torch.matmul(scores.softmax(dim=-1), v)
        F.scaled_dot_product_attention = scaled_dot_product_attention


def load_module(name, path):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def make_vit(vits, layers, c):
    """What dinov2's hub entry `dinov2_vitb14(pretrained=False)` builds, with the sizes of `c`."""
    return vits.DinoVisionTransformer(
        img_size=c["img_size"], patch_size=c["patch_size"], embed_dim=c["embed_dim"], depth=c["depth"],
        num_heads=c["num_heads"], mlp_ratio=c["mlp_ratio"],
        block_fn=partial(layers.NestedTensorBlock, attn_class=layers.MemEffAttention),
        num_register_tokens=0, init_values=1.0, ffn_layer="mlp", block_chunks=0,
        interpolate_antialias=False, interpolate_offset=0.1)


class Salad(torch.nn.Module):
    """The reference modules, put together the way the MAGiSt3R SaladWrapper does."""

    def __init__(self, refs, backbone_cfg, agg_cfg, num_trainable_blocks):
        super().__init__()
        vits, layers, dinov2_mod, salad_mod = refs
        vit = make_vit(vits, layers, backbone_cfg)
        saved = torch.hub.load
        torch.hub.load = lambda *a, **k: vit
        try:
            self.backbone = dinov2_mod.DINOv2(model_name="dinov2_vitb14", num_trainable_blocks=num_trainable_blocks,
                                              norm_layer=True, return_token=True)
        finally:
            torch.hub.load = saved
        self.backbone.num_channels = backbone_cfg["embed_dim"]  # the reference reads it from a name table
        self.aggregator = salad_mod.SALAD(num_channels=backbone_cfg["embed_dim"], **agg_cfg)
        self.register_buffer("mean", torch.tensor(MEAN).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor(STD).view(1, 3, 1, 1), persistent=False)

    def preprocess(self, images, resolution):
        x = F.interpolate(images, size=(resolution, resolution), mode="bilinear", align_corners=False,
                          antialias=True)
        return (x - self.mean) / self.std

    def forward_normalized(self, x):
        feat, cls_token = self.backbone(x)
        desc = F.normalize(self.aggregator((feat, cls_token)).float(), dim=-1)
        return dict(descriptor=desc, patch_tokens=feat.flatten(2).transpose(1, 2), cls_token=cls_token)


def perturb(model, gen):
    with torch.no_grad():
        for name, p in model.named_parameters():
            r = torch.randn(p.shape, generator=gen)
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":  # layer scale
                p.copy_(0.2 + 0.2 * torch.rand(p.shape, generator=gen))
            elif name == "aggregator.dust_bin":
                p.fill_(0.7)
            elif p.dim() == 1 and leaf == "weight":  # LayerNorm scales
                p.copy_(1 + 0.2 * r)
            elif leaf == "bias":
                p.add_(0.05 * r)
            elif name.endswith(("cls_token", "mask_token")):
                p.copy_(0.5 * r)
            elif name.endswith("pos_embed"):
                p.copy_(0.2 * r)
            else:
                fan_in = p[0].numel() if p.dim() > 1 else p.numel()
                p.mul_(0.5).add_(r * (1.0 / math.sqrt(fan_in)))


def write_safetensors(path, tensors, metadata):
    """safetensors: 8-byte little-endian header length, JSON header, raw little-endian data."""
    header, blobs, offset = {}, [], 0
    for name, t in tensors.items():
        t = t.detach().cpu().contiguous().float()
        data = t.numpy().astype("<f4").tobytes()
        header[name] = {"dtype": "F32", "shape": list(t.shape), "data_offsets": [offset, offset + len(data)]}
        blobs.append(data)
        offset += len(data)
    header["__metadata__"] = metadata
    text = json.dumps(header, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 8)
    with open(path, "wb") as f:
        f.write(struct.pack("<Q", len(text)))
        f.write(text)
        for data in blobs:
            f.write(data)


def bench(refs, args, device):
    """What `magist3r salad-bench --images N --threads T` measures, on the reference."""
    import resource
    torch.set_num_threads(args.threads)
    model = Salad(refs, RELEASED_BACKBONE, {k: v for k, v in RELEASED_AGGREGATOR.items() if k != "num_channels"},
                  4).eval()
    model.to(device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    images = torch.rand((args.bench, 3, 384, 512), generator=torch.Generator().manual_seed(0)).to(device)

    def forward():
        with forward_context(device, args.autocast):
            for i in range(0, args.bench, 8):  # batches of 8, as magist3r's default --batch
                model.forward_normalized(model.preprocess(images[i:i + 8], RELEASED_BACKBONE_RESOLUTION))

    times = timed_runs(forward, device, args.warmup, args.repeat, lambda r, s, out: print(
        f"  run {r + 1}: {s:.2f} s ({1000 * s / args.bench:.1f} ms per image)"))
    best = min(times, default=float("inf"))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"reference SALAD (torch {torch.__version__}, {args.threads} threads): best {1000 * best / args.bench:.1f} "
          f"ms per image; peak RSS {peak:.0f} MiB")
    if args.json:
        write_json(args.json, bench_record(
            "salad", device, args.autocast, sum(p.numel() for p in model.parameters()),
            {"images": args.bench, "height": 384, "width": 512, "batch": 8,
             "resolution": RELEASED_BACKBONE_RESOLUTION}, args.warmup, times))


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--salad", required=True, help="checkout of serizba/salad")
    parser.add_argument("--dinov2", required=True, help="checkout of facebookresearch/dinov2")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "data", "salad"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bench", type=int, default=0, metavar="N",
                        help="only time the reference: the released sizes (random weights) on N images of "
                             "512x384, --threads threads, and print ms per image and peak RSS")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--warmup", type=int, default=0, help="--bench: untimed runs before the timed ones")
    parser.add_argument("--json", metavar="FILE", help="--bench: also write the timings as one JSON object to FILE")
    parser.add_argument("--device", default="cpu",
                        help="where the forward passes run (cpu, cuda, cuda:N); the model is built and perturbed "
                             "on the CPU whatever the device, the outputs come back as float32")
    parser.add_argument("--autocast", choices=("none", "bf16"), default="none",
                        help="bf16: the forward passes under torch.autocast(<device type>, dtype=torch.bfloat16)")
    args = parser.parse_args()
    if not args.bench and (args.json or args.warmup):
        parser.error("--json and --warmup need --bench")
    device = resolve_device(args.device)
    if device.type == "cpu" and args.autocast == "bf16":
        install_cpu_autocast_shims()

    install_stand_ins()
    sys.path.insert(0, os.path.abspath(args.dinov2))
    import dinov2.layers as layers  # noqa: E402
    import dinov2.models.vision_transformer as vits  # noqa: E402
    dinov2_mod = load_module("salad_dinov2", os.path.join(args.salad, "models", "backbones", "dinov2.py"))
    salad_mod = load_module("salad_aggregator", os.path.join(args.salad, "models", "aggregators", "salad.py"))
    refs = (vits, layers, dinov2_mod, salad_mod)
    torch.set_grad_enabled(False)

    if args.bench:
        bench(refs, args, device)
        return

    # The released architecture's names and shapes (random init: no weights are involved).
    released = Salad(refs, RELEASED_BACKBONE, {k: v for k, v in RELEASED_AGGREGATOR.items() if k != "num_channels"},
                     4)
    os.makedirs(os.path.join(args.out, "parity"), exist_ok=True)
    rows = [f"{n}\t{tuple(p.shape)}" for n, p in released.state_dict().items()]
    with open(os.path.join(args.out, "salad_state_dict.tsv"), "w") as f:
        f.write("\n".join(rows) + "\n")
    print(f"salad_state_dict.tsv: {len(rows)} tensors, "
          f"{sum(p.numel() for p in released.state_dict().values()):,} values")
    del released

    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    model = Salad(refs, CONFIG, AGGREGATOR, NUM_TRAINABLE_BLOCKS).eval()
    perturb(model, gen)

    tensors = {f"w.{n}": p for n, p in model.state_dict().items()}
    model.to(device)  # after the weights are taken: they are those built on the CPU
    cases = {}
    # case0, case1: the whole wrapper path from images at any size (down- and up-sampling).
    # The resized input is kept for case0 only (size).
    for name, shape in (("case0", (1, 3, 400, 330)), ("case1", (2, 3, 90, 150))):
        images = torch.rand(shape, generator=gen)
        with forward_context(device, args.autocast):
            x = model.preprocess(images.to(device), CONFIG["resolution"])
            out = model.forward_normalized(x)
        x, out = to_cpu(x), {k: to_cpu(v) for k, v in out.items()}
        tensors[f"in.{name}.images"] = images
        if name == "case0":
            tensors[f"out.{name}.preprocessed"] = x
        for k, v in out.items():
            tensors[f"out.{name}.{k}"] = v
        cases[name] = {"images": list(shape), "path": "images"}
    # case2, case3: the network on already normalised inputs: the position embedding's own grid (no
    # interpolation) and a non-square grid.
    for name, shape in (("case2", (2, 3, 56, 56)), ("case3", (1, 3, 42, 70))):
        x = torch.randn(shape, generator=gen)
        with forward_context(device, args.autocast):
            out = model.forward_normalized(x.to(device))
        out = {k: to_cpu(v) for k, v in out.items()}
        tensors[f"in.{name}.normalized"] = x
        for k, v in out.items():
            tensors[f"out.{name}.{k}"] = v
        cases[name] = {"normalized": list(shape), "path": "normalized"}

    doc = {
        "config": CONFIG,
        "aggregator": AGGREGATOR,
        "cases": cases,
        "seed": args.seed,
        "notes": "Reference: serizba/salad (models/backbones/dinov2.py, models/aggregators/salad.py) with "
                 "facebookresearch/dinov2's DinoVisionTransformer, composed as the MAGiSt3R SaladWrapper. "
                 "out.<case>.descriptor [N, m*l+g] (L2-normalised), patch_tokens [N, P, C] (final norm), "
                 "cls_token [N, C]; out.case0.preprocessed: the resized, normalised input.",
    }
    with open(os.path.join(args.out, "parity", "dev.json"), "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    path = os.path.join(args.out, "parity", "dev.safetensors")
    write_safetensors(path, tensors, {"json": json.dumps(doc)})
    print(f"wrote {path}: {len(tensors)} tensors, {os.path.getsize(path) / 1e6:.2f} MB")


if __name__ == "__main__":
    main()
