"""MuJoCo models and simulation for Weave: robot, objects, scene, kinematics, environment."""
