"""Section V continuous truth in the format of truth6.json (the study's own continuous_part, 1 s record)."""
import json
from ifoadrc_core.reports._section5_config import Section5Config
from ifoadrc_core.reports._section5_parts import continuous_part
cfg = Section5Config()
rows, _ = continuous_part(cfg)
fl = {a: max(r["peak"] for r in rows if r["algorithm"] == a) - min(r["peak"] for r in rows if r["algorithm"] == a) for a in ("io", "fo", "ifo")}
for r in rows: print(r)
print(fl)
json.dump({"rows": rows, "fluctuation": fl}, open("truth5.json", "w"), indent=1, default=float)
