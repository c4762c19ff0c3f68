"""Regenerate data/sample_drag/ (drag_log.csv, dentibot.toml) byte for byte: python scripts/sample_drag.py"""

from pathlib import Path

from dentical.runtime.sample_drag import write_sample_drag

if __name__ == "__main__":
    for path in write_sample_drag(Path(__file__).resolve().parent.parent / "data" / "sample_drag"):
        print(f"wrote {path}")
