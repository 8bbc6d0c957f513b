#!/usr/bin/env python3
"""Time the reference VGGT-Omega forward pass (CPU, or --device cuda), for docs/benchmarks.md (next
to `magist3r vggt-omega-bench`, same configuration, same machine).

    python3 scripts/bench_vggt_omega_reference.py --reference /tmp/vggt_omega_ref \
        --config data/vggt_omega/bench_2blocks.json --frames 10 --height 368 --width 480 --threads 2

The configuration is magist3r's VGGT-Omega JSON (absent keys: the released 1B model); weights are
random (timing only). Prints the time of each run and the peak RSS of the process; --json FILE also
writes them as one JSON object (times of every timed run, best, mean, peak RSS and, on CUDA, the
peak of torch.cuda.max_memory_allocated() from the built model on). --warmup N runs N untimed
forward passes first. The model is built on the CPU and moved to --device; --autocast bf16 runs the
forward passes under torch.autocast(<device type>, dtype=torch.bfloat16). On CUDA the reference's
VGGTOmega.forward runs its aggregator under its own torch.autocast("cuda") whatever --autocast says.
"""
import argparse
import json
import os
import resource
import sys
import time

import torch


def main():
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--reference", required=True)
    parser.add_argument("--config", default=None)
    parser.add_argument("--frames", type=int, default=10)
    parser.add_argument("--height", type=int, default=368)
    parser.add_argument("--width", type=int, default=480)
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--repeat", type=int, default=1)
    parser.add_argument("--warmup", type=int, default=0, help="untimed forward passes before the timed ones")
    parser.add_argument("--json", metavar="FILE", help="also write the timings as one JSON object to FILE")
    parser.add_argument("--device", default="cpu", help="where the forward passes run (cpu, cuda, cuda:N)")
    parser.add_argument("--autocast", choices=("none", "bf16"), default="none",
                        help="bf16: the forward passes under torch.autocast(<device type>, dtype=torch.bfloat16)")
    args = parser.parse_args()

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    sys.path.insert(0, os.path.abspath(args.reference))
    import make_vggt_omega_vectors as vectors

    vectors.install_shims()
    device = vectors.resolve_device(args.device)
    if device.type == "cpu" and args.autocast == "bf16":
        vectors.install_cpu_autocast_shims()
    c = {"patch_size": 16, "embed_dim": 1024, "depth": 24, "num_heads": 16, "mlp_ratio": 4.0,
         "num_register_tokens": 16, "register_attention_block_indices": [2, 6, 9, 14, 20],
         "cached_layer_indices": [4, 11, 17, 23], "patch_embed": {}, "camera_head": {}, "dense_head": {}}
    if args.config:
        with open(args.config) as f:
            c.update(json.load(f))
    torch.set_num_threads(args.threads)
    t0 = time.time()
    model = vectors.build_model(c)
    with torch.no_grad():
        for name, b in model.named_buffers():
            if name.endswith("bias_mask"):
                b.fill_(1)
                b[b.numel() // 3: 2 * b.numel() // 3] = 0
    model.eval()
    n = sum(p.numel() for p in model.parameters())
    print(f"reference VGGT-Omega: {n} parameters, built in {time.time() - t0:.2f} s, "
          f"RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB, torch {torch.__version__}, "
          f"{torch.get_num_threads()} threads")
    model.to(device)
    if device.type == "cuda":
        torch.cuda.reset_peak_memory_stats(device)
    images = torch.rand((args.frames, 3, args.height, args.width), generator=torch.Generator().manual_seed(0))
    images = images.to(device)

    def forward():
        with vectors.forward_context(device, args.autocast):
            return model(images)

    def report(r, s, pred):
        print(f"  run {r + 1}: {s:.2f} s ({args.frames / s:.3f} frames/s), depth {tuple(pred['depth'].shape)}")

    with torch.no_grad():
        times = vectors.timed_runs(forward, device, args.warmup, args.repeat, report)
    best = min(times, default=float("inf"))
    print(f"  window: best {best:.2f} s; peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    if args.json:
        vectors.write_json(args.json, vectors.bench_record("vggt-omega", device, args.autocast, n, {
            "frames": args.frames, "height": args.height, "width": args.width}, args.warmup, times))


if __name__ == "__main__":
    main()
