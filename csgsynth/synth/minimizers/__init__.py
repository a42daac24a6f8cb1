"""synth/minimizers."""
