"""planners: from obstacle to command — CPA, threats, rules of the air, potential field, guidance.

Needs numpy only.
"""

from planners.avoider import Avoider, AvoiderConfig, OwnState, Plan, PotentialFieldAvoider, StraightToGoalAvoider
from planners.closest_approach import PARALLEL_REL_EPS, cpa
from planners.guidance import GuidanceConfig, velocity_to_command
from planners.obstacle import ObstacleKind, ObstacleSet, ObstacleState
from planners.pointmass import PointMass, PointMassConfig
from planners.potential_field import FieldConfig, attraction, obstacle_angle, repulsion_gain, swirl
from planners.rules import (
                            EncounterType,
                            FlightPhase,
                            Manoeuvre,
                            choose_manoeuvre,
                            classify_encounter,
                            flight_phase,
                            manoeuvre_for,
                            static_side,
)
from planners.threats import Threat, find_threats, is_threat, threat_order
from planners.waypoints import GlobalPath, WaypointTracker, find_closest
from planners.zones import SafetyZones, ZonePolicy, action_radius, collision_radius, safety_radius, turn_radius
from uavsim.flight.command import Command

__all__ = [
    "Command", "PARALLEL_REL_EPS", "cpa",
    "SafetyZones", "ZonePolicy", "action_radius", "collision_radius", "safety_radius", "turn_radius",
    "ObstacleKind", "ObstacleSet", "ObstacleState",
    "Threat", "find_threats", "is_threat", "threat_order",
    "EncounterType", "FlightPhase", "Manoeuvre", "choose_manoeuvre", "classify_encounter",
    "flight_phase", "manoeuvre_for", "static_side",
    "FieldConfig", "attraction", "obstacle_angle", "repulsion_gain", "swirl",
    "GlobalPath", "WaypointTracker", "find_closest",
    "GuidanceConfig", "velocity_to_command",
    "Avoider", "AvoiderConfig", "OwnState", "Plan", "PotentialFieldAvoider", "StraightToGoalAvoider",
    "PointMass", "PointMassConfig",
]
