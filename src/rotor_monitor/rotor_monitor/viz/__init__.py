"""Rerun: the recording and live streams of the twin."""
