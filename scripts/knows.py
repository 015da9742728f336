"""What each reference policy of the results scripts knows when it acts: the one text of
every table's "knows when it acts" column for them (scripts/results_tables.py renders it in
place of the text a results file stored, which may be an older, less complete one)."""

BEST_PASSIVE = "optimized-passive"
NOISY_LABEL = "clipped-optimal-sensors, noise 0.01, delay 1 step"
KNOWS = {
    BEST_PASSIVE: "nothing: one design for every flight",
    "switched-stiffness": "the NES transducer (y2, ẏ2) now",
    "groundhook": "the wing's and the NES's velocities now",
    "clipped-optimal": "the whole state now (a linear model: LQR, clipped)",
    "clipped-optimal-sensors": "the edge accelerometers and the NES transducer now (a Kalman "
                               "filter of a linear model)",
    NOISY_LABEL: "the same sensors with noise σ 0.01, a step late",
    "mpc": "the whole state now and the gust's velocity now (held over its plan), a perfect "
           "model; not the future disturbance",
    "oracle": "the whole episode before it starts, its disturbance included (an oracle)",
}
# texts results files stored that said less than the policy knew, and what they now read
SUPERSEDED = {"the whole state now, a perfect model; not the future disturbance": KNOWS["mpc"]}


def knows_text(stored: str) -> str:
    """The text a table shows for a row that stored ``stored``."""
    return SUPERSEDED.get(stored, stored)
