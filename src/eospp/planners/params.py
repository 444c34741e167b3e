"""Declared parameters of the planner's stages: `eospp.params` (`param`, `check`,
`described`), where every layer declares its parameters."""

from __future__ import annotations

from eospp.params import check, described, param

__all__ = ["check", "described", "param"]
