"""Recorded plans of every planner on fixed scenes: the refactoring safety net."""
