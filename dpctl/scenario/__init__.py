"""Scenario files: pydantic models, YAML loading with positions, JSON Schema export."""

from dpctl.scenario.loader import load_scenario, scenario_from_text
from dpctl.scenario.models import Scenario

__all__ = ["Scenario", "load_scenario", "scenario_from_text"]
