"""The scenario file: one YAML file describes a whole run; its sections, checked whole, and the rules across them."""
