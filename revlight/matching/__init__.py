"""Matchers: the shared contract (base) and the built-in matchers, one module each."""

from revlight.matching.base import Matcher, Matching, build_cost_volume, winner_take_all

__all__ = ["Matcher", "Matching", "build_cost_volume", "winner_take_all"]
