"""Loops and schedules that learn while they estimate: the on-line learning scheme (OLFES, paper §2.3)."""

from .olfes import LearningState, TABLE5_SCHEDULES, OlfesResult, OnlineLearning, Schedule

__all__ = ["LearningState", "TABLE5_SCHEDULES", "OlfesResult", "OnlineLearning", "Schedule"]
