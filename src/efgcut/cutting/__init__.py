"""The cutting model: settings, workpiece and tool, failure models, equilibrium, the stepper, chips."""
