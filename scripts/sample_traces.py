"""Regenerate data/sample_traces/ (both traces, truth.json) byte for byte: python scripts/sample_traces.py"""

from pathlib import Path

from dentical.sim.traces import write_samples

if __name__ == "__main__":
    for path in write_samples(Path(__file__).resolve().parent.parent / "data" / "sample_traces"):
        print(f"wrote {path}")
