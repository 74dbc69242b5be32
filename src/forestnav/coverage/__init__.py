"""Coverage: planning passes over a work area and measuring what a run worked."""
