#!/usr/bin/env python3
"""Generate magist3r's MAGMA parity vectors (data/magma/) with the reference implementation.

    # a checkout of ZoranGong/magist3r (commit d28279d8) and of facebookresearch/vggt-omega
    python3 scripts/make_magma_vectors.py --magist3r /tmp/magist3r_ref --vggt-omega /tmp/vggt_omega_ref

Both checkouts are only imported (sys.path), never modified. Needs Python with torch (Debian 12:
python3-torch 1.13). torch 1.13 lacks F.scaled_dot_product_attention (torch 2.0), which
VGGT-Omega's attention (the camera head inside MAGMA's pose head) calls; it is supplied as its
definition, softmax(q k^T / sqrt(d)) v.

How the reference is configured, without editing it:
- The small configuration sets the reference's own module constants (magist3r/model.py: PATCH,
  ENC_DIM, DEC_DIM, DEC_DEPTH, DEC_HEADS, L2W_GRID, L2W_RES, NUM_POSE_TOKENS; fusion.py: VGGT_DIM,
  SALAD_DIM, NUM_POSE_TOKENS) before MagmaModel() is built, the names of data/magma/parity/dev.json.
- MagmaPoseHead hard-codes 2048 (the camera head's width): for the small configuration its two
  members are rebuilt from the reference's own classes at `pose_head.dim_in`
  (in_proj = nn.Linear(dec_dim, dim_in), camera_head = CameraHead(dim_in)); its forward is the
  reference's.
- The camera head's K-masked qkv biases come with a `bias_mask` buffer that the reference builds
  as NaN and that only VGGT-Omega's init_weights_vit fills (ones, zeros on the key third); a
  standalone CameraHead keeps the NaN, and the released checkpoint stores the filled mask (its
  state_dict holds the buffer and load_model loads strictly). The masks are filled the way
  init_weights_vit fills them, so the vectors hold what the checkpoint holds.

What it writes (see data/magma/README.md):
  magma_state_dict.tsv     every name and shape of the released MagmaModel() (the checkpoint's
                           state_dict without enc_blocks.*, which load_model drops)
  parity/dev.json          the small configuration and the cases
  parity/dev.safetensors   w.<name>: a small random MAGMA, every parameter perturbed; in.<case>.*
                           in the layout `magist3r magma --input` reads and out.<case>.* (the
                           reference's pts3d / pts3d_in_other_view, conf, pose_enc per view)
  parity/backbones.safetensors (with --backbones) the authors' Backbones.forward (backbones.py:
                           VGGT-Omega and SALAD on a window, resampled to MAGMA's sizes) on the
                           small VGGT-Omega and SALAD of data/vggt_omega/parity and data/salad/parity,
                           formula images of 416x416; the maps stored at every 7th pixel
  parity/real.safetensors  the released widths and depths (445 M values, too many to commit): every
                           parameter and input is a formula of its name and index (formula_values,
                           which magma_test computes the same way), and only the outputs are
                           stored, the maps at every 7th pixel (out.real.pts3d_sub, conf_sub) and
                           the pose encodings whole

On a GPU (--device cuda, optionally --autocast bf16): the models are built and their weights set on
the CPU exactly as without it (the w.* weights do not depend on the device), then they and the
inputs move to the device for the forward passes, whose outputs come back as float32. --bench takes
the same options, and --warmup N and --json FILE (the timings as one JSON object). The reference
turns autocast off for its heads with torch.autocast('cuda', enabled=False); with --device cpu
--autocast bf16 that turns the CPU autocast off too (make_salad_vectors.install_cpu_autocast_shims),
and so does --backbones' VGGTOmegaWrapper around the VGGT-Omega aggregator (its autocast is
enabled=images.is_cuda). On CUDA the reference's decoder takes xFormers'
memory_efficient_attention where xformers is installed, and VGGTOmegaWrapper runs the aggregator
under its own CUDA autocast (bfloat16 where supported) whatever --autocast says.
"""
import argparse
import json
import math
import os
import sys

import torch
import torch.nn as nn
import torch.nn.functional as F

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from make_salad_vectors import write_safetensors  # noqa: E402
from reference_device import (bench_record, forward_context, install_cpu_autocast_shims,  # noqa: E402
                              resolve_device, timed_runs, to_cpu, write_json)

# Every module of the released model, smaller sizes. The head width 16 keeps RoPE's pairs; the
# camera head's 16 heads (fixed by the reference) get width 2.
CONFIG = {
    "patch": 8,
    "enc_dim": 24,
    "dec_dim": 32,
    "dec_depth": 2,
    "dec_heads": 2,
    "l2w_res": 32,
    "l2w_grid": 4,
    "num_pose_tokens": 3,
    "vggt_dim": 40,
    "salad_dim": 24,
    "pose_head": {"dim_in": 32},
}
# (case, references, new views): several of each (the max over views, the camera head over all
# views), and the smallest merge.
CASES = (("case0", 2, 3), ("case1", 1, 1))


def install_shims():
    if not hasattr(F, "scaled_dot_product_attention"):
        def scaled_dot_product_attention(q, k, v, attn_mask=None, dropout_p=0.0, is_causal=False):
            assert attn_mask is None and not is_causal and dropout_p == 0.0
            scores = torch.matmul(q, k.transpose(-2, -1)) / math.sqrt(q.shape[-1])
            return torch.matmul(scores.softmax(dim=-1), v)
        F.scaled_dot_product_attention = scaled_dot_product_attention


# The reference's values of those constants (magist3r/__init__.py, model.py, fusion.py).
RELEASED = {"patch": 16, "enc_dim": 1024, "dec_dim": 768, "dec_depth": 12, "dec_heads": 12, "l2w_res": 224,
            "l2w_grid": 14, "num_pose_tokens": 17, "vggt_dim": 2048, "salad_dim": 768}


def configure(c):
    """Set the reference's module constants to `c` (None: the released values)."""
    import magist3r.fusion as fusion
    import magist3r.model as model
    c = RELEASED if c is None else c
    model.PATCH, model.ENC_DIM, model.DEC_DIM = c["patch"], c["enc_dim"], c["dec_dim"]
    model.DEC_DEPTH, model.DEC_HEADS = c["dec_depth"], c["dec_heads"]
    model.L2W_GRID, model.L2W_RES, model.NUM_POSE_TOKENS = c["l2w_grid"], c["l2w_res"], c["num_pose_tokens"]
    fusion.VGGT_DIM, fusion.SALAD_DIM, fusion.NUM_POSE_TOKENS = c["vggt_dim"], c["salad_dim"], c["num_pose_tokens"]


def build(c):
    from magist3r.model import MagmaModel
    from vggt_omega.models.heads import CameraHead
    configure(c)
    m = MagmaModel()
    if c is not None:
        m.pose_head.in_proj = nn.Linear(c["dec_dim"], c["pose_head"]["dim_in"])
        m.pose_head.camera_head = CameraHead(dim_in=c["pose_head"]["dim_in"])
    with torch.no_grad():
        for module in m.modules():
            if getattr(module, "bias_mask", None) is not None:
                o = module.out_features
                module.bias_mask.fill_(1)
                module.bias_mask[o // 3: 2 * o // 3].fill_(0)
    return m.eval()


def perturb(model, gen):
    with torch.no_grad():
        for name, p in model.named_parameters():
            r = torch.randn(p.shape, generator=gen)
            leaf = name.rsplit(".", 1)[-1]
            if leaf == "gamma":  # layer scale (the camera head's blocks)
                p.copy_(0.2 + 0.2 * torch.rand(p.shape, generator=gen))
            elif p.dim() == 1 and leaf == "weight":  # LayerNorm scales
                p.copy_(1 + 0.2 * r)
            elif leaf.endswith("bias"):
                p.add_(0.05 * r)
            elif leaf in ("pose_pos_embed", "void_pe_token"):
                p.copy_(0.5 * r)
            else:
                fan_in = p[0].numel() if p.dim() > 1 else p.numel()
                p.mul_(0.5).add_(r * (1.0 / math.sqrt(fan_in)))


def fnv1a64(text):
    h = 0xCBF29CE484222325
    for byte in text.encode():
        h = ((h ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return h


def formula_values(name, shape, kind):
    """sin(0.61803 i + phase(name)) over the flat index i, in float64, scaled by kind; then float32."""
    n = 1
    for d in shape:
        n *= d
    phase = (fnv1a64(name) % 10007) / 10007.0 * 2 * math.pi
    t = torch.sin(torch.arange(n, dtype=torch.float64) * 0.61803 + phase)
    if kind == "gamma":
        t = 0.3 + 0.1 * t
    elif kind == "norm":
        t = 1 + 0.1 * t
    elif kind == "bias":
        t = 0.02 * t
    elif kind == "embed":
        t = 0.5 * t
    elif kind == "weight":
        t = t * math.sqrt(3.0 / (n // shape[0]))
    return t.float().reshape(shape)


def parameter_kind(name, t):
    leaf = name.rsplit(".", 1)[-1]
    if leaf == "gamma":
        return "gamma"
    if t.dim() == 1 and leaf == "weight":
        return "norm"
    if leaf.endswith("bias"):
        return "bias"
    if leaf in ("pose_pos_embed", "void_pe_token"):
        return "embed"
    return "weight"


def formula_fill(model):
    with torch.no_grad():
        for name, p in model.named_parameters():
            p.copy_(formula_values(name, tuple(p.shape), parameter_kind(name, p)))


def reference_views(inputs, refs):
    """magist3r's input layout (references first) as the views MagmaModel.forward takes (batch 1)."""
    views = []
    for i in range(inputs["vggt_tokens"].shape[0]):
        view = {k: inputs[k][i:i + 1] for k in ("vggt_tokens", "pose_tokens", "salad_tokens")}
        if i < refs:
            view["pts3d_world"] = inputs["ref_pts"][i:i + 1]
        else:
            view["pts3d_cam"] = inputs["src_pts"][i - refs:i - refs + 1]
        views.append(view)
    return views


def stacked_outputs(results, refs):
    """The reference's per-view results stacked in magist3r's output layout."""
    return {
        "pts3d": torch.cat([r["pts3d"] if i < refs else r["pts3d_in_other_view"] for i, r in enumerate(results)]),
        "conf": torch.cat([r["conf"] for r in results]),
        "pose_enc": torch.cat([r["pose_enc"] for r in results]),
    }


def run_case(model, c, refs, news, gen, device=torch.device("cpu"), autocast="none"):
    """The inputs in magist3r's layout (on the CPU) and the reference's outputs (float32 on the CPU),
    stacked over views; the forward pass runs on `device`."""
    res, grid, n = c["l2w_res"], c["l2w_grid"] ** 2, c["num_pose_tokens"]
    v = refs + news
    inputs = {
        "ref_pts": torch.randn((refs, res, res, 3), generator=gen),
        "src_pts": torch.randn((news, res, res, 3), generator=gen) + torch.tensor([0.0, 0.0, 1.5]),
        "vggt_tokens": torch.randn((v, grid, c["vggt_dim"]), generator=gen),
        "pose_tokens": torch.randn((v, n, c["vggt_dim"]), generator=gen),
        "salad_tokens": torch.randn((v, grid, c["salad_dim"]), generator=gen),
    }
    views = reference_views({k: t.to(device) for k, t in inputs.items()}, refs)
    with forward_context(device, autocast):
        out = stacked_outputs(model(views, list(range(refs))), refs)
    return inputs, {k: to_cpu(t) for k, t in out.items()}


def real_vectors(path, device=torch.device("cpu"), autocast="none"):
    """The released model with formula weights on formula inputs (2 references, 2 new views)."""
    c = {"l2w_res": 224, "l2w_grid": 14, "num_pose_tokens": 17, "vggt_dim": 2048, "salad_dim": 768}
    model = build(None)
    formula_fill(model)
    model.to(device)
    refs, news = 2, 2
    v, res, grid, n = refs + news, c["l2w_res"], c["l2w_grid"] ** 2, c["num_pose_tokens"]
    inputs = {
        "ref_pts": formula_values("in.ref_pts", (refs, res, res, 3), "raw"),
        "src_pts": formula_values("in.src_pts", (news, res, res, 3), "raw") + torch.tensor([0.0, 0.0, 1.5]),
        "vggt_tokens": formula_values("in.vggt_tokens", (v, grid, c["vggt_dim"]), "raw"),
        "pose_tokens": formula_values("in.pose_tokens", (v, n, c["vggt_dim"]), "raw"),
        "salad_tokens": formula_values("in.salad_tokens", (v, grid, c["salad_dim"]), "raw"),
    }
    views = reference_views({k: t.to(device) for k, t in inputs.items()}, refs)
    with forward_context(device, autocast):
        out = stacked_outputs(model(views, list(range(refs))), refs)
    out = {k: to_cpu(t) for k, t in out.items()}
    tensors = {"out.real.pts3d_sub": out["pts3d"][:, ::7, ::7], "out.real.conf_sub": out["conf"][:, ::7, ::7],
               "out.real.pose_enc": out["pose_enc"]}
    doc = {"references": refs, "new_views": news, "subsample": 7,
           "notes": "MagmaModel() with formula weights (make_magma_vectors.formula_values) on formula inputs"}
    write_safetensors(path, tensors, {"json": json.dumps(doc)})
    print(f"wrote {path}: {os.path.getsize(path) / 1e3:.0f} kB")


def bench(args, device):
    """What `magist3r magma-bench --refs R --views S --threads T` measures, on the reference."""
    import resource
    torch.set_num_threads(args.threads)
    model = build(None)
    n_params = sum(p.numel() for p in model.parameters())
    model.to(device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    c = RELEASED
    refs, news = args.bench_refs, args.bench_views
    gen = torch.Generator().manual_seed(0)
    v = refs + news
    inputs = {
        "ref_pts": torch.randn((refs, c["l2w_res"], c["l2w_res"], 3), generator=gen),
        "src_pts": torch.randn((news, c["l2w_res"], c["l2w_res"], 3), generator=gen),
        "vggt_tokens": torch.randn((v, c["l2w_grid"] ** 2, c["vggt_dim"]), generator=gen),
        "pose_tokens": torch.randn((v, c["num_pose_tokens"], c["vggt_dim"]), generator=gen),
        "salad_tokens": torch.randn((v, c["l2w_grid"] ** 2, c["salad_dim"]), generator=gen)}
    views = reference_views({k: t.to(device) for k, t in inputs.items()}, refs)

    def forward():
        with forward_context(device, args.autocast):
            return model(views, list(range(refs)))

    times = timed_runs(forward, device, args.warmup, args.repeat,
                       lambda r, s, out: print(f"  run {r + 1}: {s:.2f} s per merge"))
    best = min(times, default=float("inf"))
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"reference MAGMA (torch {torch.__version__}, {args.threads} threads, {refs} references + {news} new views): "
          f"best {best:.2f} s per merge; peak RSS {peak:.0f} MiB")
    if args.json:
        write_json(args.json, bench_record("magma", device, args.autocast, n_params,
                                           {"refs": refs, "views": news}, args.warmup, times))


def read_safetensors(path, prefix):
    """The tensors of a safetensors file whose names start with `prefix` (prefix removed)."""
    import struct as _struct
    import numpy as np
    with open(path, "rb") as f:
        n = _struct.unpack("<Q", f.read(8))[0]
        header = json.loads(f.read(n))
        base = 8 + n
        out = {}
        for k, v in header.items():
            if k == "__metadata__" or not k.startswith(prefix):
                continue
            a, b = v["data_offsets"]
            f.seek(base + a)
            assert v["dtype"] == "F32", k
            out[k[len(prefix):]] = torch.from_numpy(np.frombuffer(f.read(b - a), "<f4").copy()).reshape(v["shape"])
    return out


def backbones_vectors(args, device):
    """Backbones.forward of the release around the small VGGT-Omega and SALAD of our parity data."""
    data = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data")
    import make_salad_vectors as sv
    import make_vggt_omega_vectors as ov
    ov.install_shims()
    sv.install_stand_ins()
    sys.path.insert(0, os.path.abspath(args.dinov2))
    import dinov2.layers as layers
    import dinov2.models.vision_transformer as vits
    dinov2_mod = sv.load_module("salad_dinov2", os.path.join(args.salad, "models", "backbones", "dinov2.py"))
    salad_mod = sv.load_module("salad_aggregator", os.path.join(args.salad, "models", "aggregators", "salad.py"))
    import magist3r.backbones as bb

    with open(os.path.join(data, "vggt_omega", "parity", "dev.json")) as f:
        omega_cfg = json.load(f)["config"]
    omega = ov.build_model(omega_cfg)
    omega.load_state_dict(read_safetensors(os.path.join(data, "vggt_omega", "parity", "dev.safetensors"), "w."))
    omega.eval()
    with open(os.path.join(data, "salad", "parity", "dev.json")) as f:
        salad_doc = json.load(f)
    salad = sv.Salad((vits, layers, dinov2_mod, salad_mod), salad_doc["config"], salad_doc["aggregator"],
                     sv.NUM_TRAINABLE_BLOCKS)
    salad.load_state_dict(read_safetensors(os.path.join(data, "salad", "parity", "dev.safetensors"), "w."))
    salad.eval()

    # The reference wrappers without their checkpoint loading (their forward is the release's).
    vw = bb.VGGTOmegaWrapper.__new__(bb.VGGTOmegaWrapper)
    nn.Module.__init__(vw)
    vw.model, vw.patch_size = omega, omega_cfg["patch_size"]
    sw = bb.SaladWrapper.__new__(bb.SaladWrapper)
    nn.Module.__init__(sw)
    sw.backbone, sw.aggregator, sw.resolution = salad.backbone, salad.aggregator, salad_doc["config"]["resolution"]
    sw.register_buffer("mean", torch.tensor((0.485, 0.456, 0.406)).view(1, 3, 1, 1), persistent=False)
    sw.register_buffer("std", torch.tensor((0.229, 0.224, 0.225)).view(1, 3, 1, 1), persistent=False)
    backbones = bb.Backbones.__new__(bb.Backbones)
    nn.Module.__init__(backbones)
    backbones.vggt, backbones.salad = vw, sw
    bb.NUM_POSE_TOKENS = 1 + omega_cfg["num_register_tokens"]  # its assert, for the small model

    images = 0.5 + 0.5 * formula_values("in.backbones.images", (2, 3, 416, 416), "raw")
    backbones.to(device)
    with forward_context(device, args.autocast):
        out = backbones(images[None].to(device))
    out = {k: to_cpu(t) for k, t in out.items()}
    sub = lambda t: t[0][:, ::7, ::7].contiguous()  # noqa: E731
    tensors = {
        "out.vggt_tokens": out["vggt_tokens"][0], "out.pose_tokens": out["pose_tokens"][0],
        "out.cam_points_sub": sub(out["cam_points"]), "out.world_points_sub": sub(out["world_points"]),
        "out.depth_conf_sub": sub(out["depth_conf"]), "out.vggt_c2w": out["vggt_c2w"][0],
        "out.pose_enc": out["pose_enc"][0], "out.salad_tokens": out["salad_tokens"][0],
        "out.global_descriptor": out["global_descriptor"][0]}
    doc = {"images": [2, 3, 416, 416], "subsample": 7,
           "notes": "Backbones.forward (ZoranGong/magist3r backbones.py) on data/vggt_omega/parity and "
                    "data/salad/parity dev weights; images 0.5 + 0.5 * formula_values('in.backbones.images')"}
    path = os.path.join(args.out, "parity", "backbones.safetensors")
    write_safetensors(path, tensors, {"json": json.dumps(doc)})
    print(f"wrote {path}: {os.path.getsize(path) / 1e3:.0f} kB")


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--magist3r", required=True, help="checkout of ZoranGong/magist3r")
    parser.add_argument("--vggt-omega", required=True, help="checkout of facebookresearch/vggt-omega")
    parser.add_argument("--out", default=os.path.join(os.path.dirname(__file__), "..", "data", "magma"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--bench", action="store_true",
                        help="only time the reference at the released widths (random weights) per merge")
    parser.add_argument("--bench-refs", type=int, default=6)
    parser.add_argument("--bench-views", type=int, default=10)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--backbones", action="store_true",
                        help="only write parity/backbones.safetensors (needs --salad and --dinov2 checkouts)")
    parser.add_argument("--salad", help="checkout of serizba/salad (--backbones)")
    parser.add_argument("--dinov2", help="checkout of facebookresearch/dinov2 (--backbones)")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--dev-only", action="store_true",
                        help="write the dev vectors only, not parity/real.safetensors (the release widths with "
                             "formula weights: about a minute on a CPU; scripts/device_check.sh)")
    parser.add_argument("--warmup", type=int, default=0, help="--bench: untimed merges before the timed ones")
    parser.add_argument("--json", metavar="FILE", help="--bench: also write the timings as one JSON object to FILE")
    parser.add_argument("--device", default="cpu",
                        help="where the forward passes run (cpu, cuda, cuda:N); the models are built and their "
                             "weights set on the CPU whatever the device, the outputs come back as float32")
    parser.add_argument("--autocast", choices=("none", "bf16"), default="none",
                        help="bf16: the forward passes under torch.autocast(<device type>, dtype=torch.bfloat16)")
    args = parser.parse_args()
    if not args.bench and (args.json or args.warmup):
        parser.error("--json and --warmup need --bench")
    device = resolve_device(args.device)
    if device.type == "cpu" and args.autocast == "bf16":
        install_cpu_autocast_shims()

    install_shims()
    sys.path.insert(0, os.path.abspath(args.vggt_omega))
    sys.path.insert(0, os.path.abspath(args.magist3r))
    torch.set_grad_enabled(False)
    if args.bench:
        bench(args, device)
        return
    if args.backbones:
        backbones_vectors(args, device)
        return
    os.makedirs(os.path.join(args.out, "parity"), exist_ok=True)

    # The released architecture's names and shapes (random init; no weights are involved).
    released = build(None)
    rows = [f"{k}\t{tuple(t.shape)}" for k, t in released.state_dict().items()]
    with open(os.path.join(args.out, "magma_state_dict.tsv"), "w") as f:
        f.write("# MagmaModel() of ZoranGong/magist3r d28279d8: the state_dict load_model loads strictly "
                "(magist3r.pth without enc_blocks.*)\n")
        f.write("\n".join(rows) + "\n")
    print(f"magma_state_dict.tsv: {len(rows)} tensors, "
          f"{sum(t.numel() for t in released.state_dict().values()):,} values")
    del released

    torch.manual_seed(args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    model = build(CONFIG)
    perturb(model, gen)
    tensors = {f"w.{k}": t for k, t in model.state_dict().items()}
    model.to(device)  # after the weights are taken: they are those built on the CPU
    cases = {}
    for name, refs, news in CASES:
        inputs, outputs = run_case(model, CONFIG, refs, news, gen, device, args.autocast)
        for k, t in inputs.items():
            tensors[f"in.{name}.{k}"] = t
        for k, t in outputs.items():
            tensors[f"out.{name}.{k}"] = t
        cases[name] = {"references": refs, "new_views": news}
    doc = {
        "config": CONFIG,
        "cases": cases,
        "seed": args.seed,
        "notes": "Reference: ZoranGong/magist3r d28279d8 (magist3r/model.py MagmaModel.forward, references first). "
                 "in.<case>.ref_pts [R,res,res,3], src_pts [S,res,res,3], vggt_tokens [V,grid^2,vggt_dim], "
                 "pose_tokens [V,num_pose_tokens,vggt_dim], salad_tokens [V,grid^2,salad_dim]; out.<case>.pts3d "
                 "[V,res,res,3] (references' pts3d, then the new views' pts3d_in_other_view), conf [V,res,res], "
                 "pose_enc [V,9].",
    }
    with open(os.path.join(args.out, "parity", "dev.json"), "w") as f:
        json.dump(doc, f, indent=2)
        f.write("\n")
    path = os.path.join(args.out, "parity", "dev.safetensors")
    write_safetensors(path, tensors, {"json": json.dumps(doc)})
    print(f"wrote {path}: {len(tensors)} tensors, {os.path.getsize(path) / 1e6:.2f} MB")
    if not args.dev_only:
        real_vectors(os.path.join(args.out, "parity", "real.safetensors"), device, args.autocast)


if __name__ == "__main__":
    main()
