"""``triwheel report``: the Section V study (ablations, Monte-Carlo, robustness) as one HTML page."""
