"""Scenario files: pydantic models, YAML loading with positions, JSON Schema export."""

from dpctl.scenario.loader import InputError, Problem, load_scenario, scenario_from_text
from dpctl.scenario.models import Scenario

__all__ = ["InputError", "Problem", "Scenario", "load_scenario", "scenario_from_text"]
