"""The regions of the LV template's surface: every vertex and face is endocardium, epicardium or basal rim."""

__all__ = ["REGION_ENDO", "REGION_EPI", "REGION_BASE", "REGION_NAMES"]

REGION_ENDO, REGION_EPI, REGION_BASE = 0, 1, 2
REGION_NAMES = {REGION_ENDO: "endocardium", REGION_EPI: "epicardium", REGION_BASE: "base"}
