"""The Section V scenario and its run: the system, the roles its analysis reads, one run into a
results folder (CSV, summary, Fig. 6 and 7), the in-process models."""
