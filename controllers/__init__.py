"""Navigation functions and favoured-direction controllers (no MuJoCo here)."""

from controllers.central import FavouredController, WholeSpaceController
from controllers.directions import (
    HalfDirections,
    axes,
    cube_directions,
    half_directions,
    spanning_constant,
)
from controllers.errors import ScenarioError
from controllers.grid_check import KCheck, check_k, choose_k
from controllers.kinematic import (
    REACH_DISTANCE,
    BatchResult,
    KinematicResult,
    NavigationResult,
    simulate,
    simulate_batch,
)
from controllers.laws import (
    Argmax,
    Command,
    Controller,
    DirectionTable,
    Saturation,
    a_for_period,
    direction_table,
    favoured_law,
    half_direction_law,
    rotation,
    whole_space_law,
)
from controllers.navcheck import AUTO, K_LADDER, NavigationCheck
from controllers.navigation import NavigationFunction, TeamNavigationFunction
from controllers.scenario import (
    CONTROLLERS,
    ControllerSettings,
    ErrorSettings,
    NavigationSettings,
    Robot,
    Scenario,
    SimulationSettings,
    load_scenario,
    read_toml,
    scenario_from_dict,
)
from controllers.se2 import se2_step, wrap_angle
from controllers.shaping import Shaping, body_gradient
from controllers.team_check import MultiKCheck, check_k_multi, choose_k_multi
from controllers.team_kinematic import MultiKinematicResult, RobotTrack, simulate_multi
from controllers.team_world import MultiRobotWorld, robot_pairs
from controllers.transformation import TransformationNavigation
from controllers.velocity_error import (
    ErrorFunction,
    ErrorModel,
    FunctionError,
    NoError,
    PaperError,
    Spread,
    as_error_model,
    mixing,
)
from controllers.world import Disc, SphereWorld, random_world

__all__ = [
    "CONTROLLERS",
    "REACH_DISTANCE",
    "Argmax",
    "BatchResult",
    "Command",
    "Controller",
    "ControllerSettings",
    "DirectionTable",
    "Disc",
    "ErrorFunction",
    "ErrorModel",
    "ErrorSettings",
    "FavouredController",
    "FunctionError",
    "HalfDirections",
    "KCheck",
    "KinematicResult",
    "MultiKCheck",
    "MultiKinematicResult",
    "TeamNavigationFunction",
    "TransformationNavigation",
    "MultiRobotWorld",
    "WholeSpaceController",
    "NavigationFunction",
    "NavigationCheck",
    "AUTO",
    "K_LADDER",
    "NavigationResult",
    "NavigationSettings",
    "NoError",
    "PaperError",
    "Robot",
    "Scenario",
    "ScenarioError",
    "Saturation",
    "Shaping",
    "SimulationSettings",
    "RobotTrack",
    "SphereWorld",
    "Spread",
    "a_for_period",
    "as_error_model",
    "axes",
    "body_gradient",
    "check_k",
    "check_k_multi",
    "choose_k",
    "choose_k_multi",
    "cube_directions",
    "direction_table",
    "favoured_law",
    "half_direction_law",
    "half_directions",
    "load_scenario",
    "mixing",
    "random_world",
    "read_toml",
    "rotation",
    "scenario_from_dict",
    "se2_step",
    "simulate",
    "robot_pairs",
    "spanning_constant",
    "simulate_batch",
    "simulate_multi",
    "whole_space_law",
    "wrap_angle",
]
