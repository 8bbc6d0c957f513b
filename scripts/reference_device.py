"""What the reference scripts share to run a reference implementation on a device
(scripts/make_*_vectors.py, scripts/bench_vggt_omega_reference.py, scripts/device_check.sh):
--device and --autocast, the CPU autocast shims, timed runs and the benchmark's JSON record (the
record `magist3r <network>-bench --json` writes too; docs/device_check.md)."""
import contextlib
import json
import sys

import torch
import torch.nn.functional as F


def resolve_device(name):
    """The torch device of --device (cpu, cuda, cuda:N); exits with a clear error where it is not there."""
    try:
        device = torch.device(name)
    except RuntimeError as e:
        sys.exit(f"--device {name}: {e}")
    if device.type == "cuda":
        if not torch.cuda.is_available():
            sys.exit(f"--device {name}: this torch ({torch.__version__}) has no CUDA device "
                     "(torch.cuda.is_available() is False); use --device cpu")
        if device.index is not None and device.index >= torch.cuda.device_count():
            sys.exit(f"--device {name}: there are {torch.cuda.device_count()} CUDA devices")
    elif device.type != "cpu":
        sys.exit(f"--device {name}: only cpu and cuda[:N] are supported")
    return device


@contextlib.contextmanager
def float32_on_cuda():
    """--device cuda --autocast none: a reference's own torch.autocast("cuda", ...) (VGGTOmega.forward
    and the MAGiSt3R backbones wrap their aggregators in one) made a disabled one for the scope, the
    reference's files untouched, so that the outputs are float32 throughout and comparable with a
    float32 port at 1e-4."""
    real = torch.autocast

    def autocast(device_type, *args, **kwargs):
        if device_type == "cuda":
            kwargs["enabled"] = False
        return real(device_type, *args, **kwargs)

    torch.autocast = autocast
    try:
        yield
    finally:
        torch.autocast = real


def forward_context(device, autocast):
    """--autocast: none (on CUDA: float32_on_cuda), or bf16 (torch.autocast on the device's type
    with dtype bfloat16)."""
    if autocast == "none":
        return float32_on_cuda() if device.type == "cuda" else contextlib.nullcontext()
    return torch.autocast(device.type, dtype=torch.bfloat16)


def install_cpu_autocast_shims():
    """--device cpu --autocast bf16 only: the CPU autocast made to behave as the CUDA one the references
    are written for. (1) The references turn autocast off for their heads with
    torch.autocast("cuda", enabled=False) or torch.cuda.amp.autocast(enabled=False), which leaves a
    CPU autocast on (VGGT-Omega's DenseHead then raises on its bfloat16 outputs): those turn the CPU
    autocast off too. (2) torch 1.13's CPU autocast leaves layer_norm and group_norm to their kernels,
    which want input and weight of one dtype there (the bfloat16 output of an autocast linear into a
    LayerNorm fails): where a probe fails so, both run in float32 under CPU autocast, as CUDA
    autocast runs them (they are on its float32 list)."""
    autocast, cuda_autocast = torch.autocast, torch.cuda.amp.autocast

    class Autocast(autocast):
        def __init__(self, device_type, dtype=None, enabled=True, cache_enabled=None):
            if device_type == "cuda" and not enabled:
                device_type, dtype = "cpu", None  # off: its dtype (float16 on a CPU-only torch) is unused
            super().__init__(device_type, dtype=dtype, enabled=enabled, cache_enabled=cache_enabled)

    def cuda_amp_autocast(enabled=True, dtype=torch.float16, cache_enabled=True):
        if not enabled:
            return autocast("cpu", enabled=False)
        return cuda_autocast(enabled=enabled, dtype=dtype, cache_enabled=cache_enabled)

    torch.autocast, torch.cuda.amp.autocast = Autocast, cuda_amp_autocast
    x, one, zero = torch.zeros((1, 2, 2), dtype=torch.bfloat16), torch.ones(2), torch.zeros(2)
    probes = {"layer_norm": lambda fn: fn(x, (2,), one, zero), "group_norm": lambda fn: fn(x, 1, one, zero)}
    for name, probe in probes.items():
        fn = getattr(F, name)
        try:
            with torch.autocast("cpu", dtype=torch.bfloat16):
                probe(fn)
            continue
        except RuntimeError:
            pass

        def float32(*args, _fn=fn, **kwargs):
            if torch.is_autocast_cpu_enabled():
                cast = lambda a: a.float() if torch.is_tensor(a) and a.is_floating_point() else a  # noqa: E731
                args, kwargs = [cast(a) for a in args], {k: cast(v) for k, v in kwargs.items()}
            return _fn(*args, **kwargs)

        setattr(F, name, float32)


def to_cpu(t):
    """An output as float32 on the CPU (the tensor itself where it already is one)."""
    return None if t is None else t.float().cpu()


def timed_runs(forward, device, warmup, repeat, report):
    """`warmup` untimed calls of forward(), then `repeat` timed ones (on CUDA synchronised before the
    start and before the stop); report(r, seconds, output) after each timed one. Returns the times."""
    import time
    sync = (lambda: torch.cuda.synchronize(device)) if device.type == "cuda" else (lambda: None)
    for _ in range(warmup):
        forward()
    times = []
    for r in range(repeat):
        sync()
        start = time.perf_counter()
        out = forward()
        sync()
        times.append(time.perf_counter() - start)
        report(r, times[-1], out)
        del out  # not held through the next pass (peak memory)
    return times


def bench_record(network, device, autocast, parameters, inputs, warmup, times):
    """The --json object of a benchmark."""
    import resource
    return {
        "impl": "reference", "network": network, "device": str(device), "autocast": autocast,
        "torch": str(torch.__version__), "threads": torch.get_num_threads(), "parameters": parameters,
        "inputs": inputs, "warmup": warmup, "times_s": times, "best_s": min(times) if times else None,
        "mean_s": sum(times) / len(times) if times else None,
        "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
        "peak_gpu_mib": torch.cuda.max_memory_allocated(device) / 2 ** 20 if device.type == "cuda" else None,
    }


def write_json(path, doc):
    with open(path, "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    print(f"wrote {path}")
