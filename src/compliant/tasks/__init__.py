"""The thesis experiments: configuration schema, built-in experiments, phase state machine, runner."""
