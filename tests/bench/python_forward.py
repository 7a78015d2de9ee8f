#!/usr/bin/env python3
"""The reference DTFCN forward from PyTorch in Python, for comparison with
nets_bench (same architecture, same input size, same threads, same LibTorch
build: Debian's python3-torch links the same libtorch1.13).

    python3 tests/bench/python_forward.py --threads 2 [--frames 1500] [--repeats 50]

Prints the median forward time in ms and GFLOP/s (FLOPs counted as in
model/nets ForwardFlops).
"""
import argparse
import statistics
import time

import torch
import torch.nn.functional as F


class Dtfcn(torch.nn.Module):
    def __init__(self, joints=31, classes=10, channels=128, w=3, layers=4):
        super().__init__()
        self.spatial = torch.nn.Conv2d(3, channels, (joints, w), padding=(0, (w - 1) // 2))
        self.temporal = torch.nn.ModuleList(
            torch.nn.Conv1d(channels, channels, w, dilation=w ** (l + 1), padding=(w ** (l + 1)) * (w - 1) // 2)
            for l in range(layers))
        self.classifier = torch.nn.Conv1d(channels, classes, 1)

    def forward(self, x):
        h = F.relu(self.spatial(x).squeeze(2))
        for i, conv in enumerate(self.temporal):
            h = conv(h)
            if i + 1 == len(self.temporal):
                r = F.relu(h)
                h = r / (r.max(dim=1, keepdim=True)[0] + 1e-5)
            else:
                h = F.relu(h)
        return self.classifier(h)


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--frames", type=int, default=1500)
    p.add_argument("--repeats", type=int, default=50)
    a = p.parse_args()
    torch.set_num_threads(a.threads)
    torch.manual_seed(1)
    net = Dtfcn().eval()
    x = torch.rand(1, 3, 31, a.frames)
    j, k, c, w, t = 31, 10, 128, 3, a.frames
    flops = 2 * t * (c * 3 * j * w + 4 * c * c * w + k * c)
    with torch.inference_mode():
        for _ in range(3):
            net(x)
        times = []
        for _ in range(a.repeats):
            start = time.perf_counter()
            net(x)
            times.append(time.perf_counter() - start)
    ms = statistics.median(times) * 1e3
    print(f"python_forward threads={a.threads} frames={t} median_ms={ms:.3f} GFLOP/s={flops / ms / 1e6:.1f} "
          f"torch={torch.__version__}")


if __name__ == "__main__":
    main()
