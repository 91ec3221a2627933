"""A framework for coordinating factorised action dimensions with centralised critics."""
