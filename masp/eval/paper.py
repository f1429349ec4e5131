"""The preprint's validation episodes that can be rebuilt: Table 2 rows 11-20, whose passenger logs
are in the published repository (rows 1-10 have none). Each becomes an explicit scenario."""

from __future__ import annotations

import json
from pathlib import Path

import pandas as pd

from masp.data import PAPER_EPISODES

from .runner import Episode


def _logged() -> list[dict]:
    episodes = json.loads(PAPER_EPISODES.read_text())["episodes"]
    return sorted((e for e in episodes if e.get("table2_row")), key=lambda e: e["table2_row"])


def paper_validation_episodes() -> list[Episode]:
    """Episodes with the logged demand of Table 2 rows 11-20, in row order (``seed`` = the row)."""
    out = []
    for i, ep in enumerate(_logged()):
        passengers = sorted(ep["passengers"], key=lambda p: int(p["name"][1:]))  # P1..P6 generation order
        scenario = tuple(
            {"origin": p["origin"], "destination": p["destination"], "request_time": p["generate_step"]}
            for p in passengers
        )
        out.append(Episode(i, ep["table2_row"], scenario))
    return out


def paper_reference_table() -> pd.DataFrame:
    """The paper's DRL and DARP columns of Table 2 for those rows, and the published DARP model rerun."""
    rows = []
    for ep in _logged():
        drl, darp, rerun = ep["paper_table2_DRL"], ep["paper_table2_DARP"], ep["rerun_offline_darp_committed_code"]
        rows.append(
            {
                "row": ep["table2_row"],
                "paper DRL W": drl["avg_wait"],
                "paper DRL IV": drl["avg_in_vehicle"],
                "paper DRL end": drl["episode_end_time"],
                "paper DARP W": darp["avg_wait"],
                "paper DARP IV": darp["avg_in_vehicle"],
                "paper DARP end": darp["episode_end_time"],
                "published DARP distance": rerun["route_distance"],
            }
        )
    return pd.DataFrame(rows)


def paper_side_by_side(rows: list[dict], out: Path) -> str:
    """The paper's Table 2 columns for rows 11-20 beside every evaluated method's W, IV, end time and
    passengers served (the means are over them), and the DARP route distance beside the published model's;
    written as CSV and Markdown."""
    from .report import markdown_table

    df = pd.DataFrame(rows)
    table = paper_reference_table()
    for method in df["method"].unique():
        part = df[df["method"] == method].sort_values("episode")
        for metric, label in (("mean_wait", "W"), ("mean_in_vehicle", "IV"), ("end_time", "end"), ("served", "served")):
            table[f"{method} {label}"] = part[metric].to_numpy()
        if method.startswith("offline_darp"):
            table[f"{method} distance"] = part["distance"].to_numpy()
    text = "### Table 2 rows 11-20: the paper's columns beside masp's\n\n" + markdown_table(table) + "\n"
    out.mkdir(parents=True, exist_ok=True)
    (out / "paper_rows_11_20.md").write_text(text)
    table.to_csv(out / "paper_rows_11_20.csv", index=False)
    return text
