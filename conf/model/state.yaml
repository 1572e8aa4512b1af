# The privileged-state baseline (diagnostic ladder step 2): proprioception + the simulator's object poses
# through an MLP, the same flow-matching action expert and controller as the vision policies.
family: flow
encoder: state
width: 256
state_layers: 3
flow_steps: 10
