# Print every registered component: kind, name, provider package, module.
name: list  # registered task
