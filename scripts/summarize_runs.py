"""Print a table of experiment outputs: python scripts/summarize_runs.py runs/NAME ..."""
import json
import sys
from pathlib import Path


def main(paths) -> int:
    rows = []
    for path in map(Path, paths):
        summary_file = path / "summary.json"
        if not summary_file.is_file():
            rows.append((path.name, "no summary", "", "", "", str(path)))
            continue
        s = json.loads(summary_file.read_text())
        final = s.get("final", {})
        faults = ", ".join(f"{f['joint']} {1e3 * f['detection_delay_s']:.0f} ms"
                           for f in s.get("detected_faults", [])) or "-"
        rows.append((s["experiment"], "met" if s.get("criteria_met") else "MISSED",
                     f"{final.get('max_abs_position_error', float('nan')):.1e}",
                     f"{final.get('time_s', float('nan')):.1f} s", faults, str(path)))
    header = ("experiment", "criteria", "final |e|", "sim time", "fault detected", "outputs")
    widths = [max(len(str(r[i])) for r in rows + [header]) for i in range(len(header))]
    for row in [header] + rows:
        print("  ".join(str(c).ljust(w) for c, w in zip(row, widths)))
    print("Each outputs directory holds bag/ (rosbag2, MCAP), summary.json and the figures "
          "(*.png); see README.md, 'Experiments'.")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
