# A small FlowPolicy on the BEV image (dexbev/policies/flow/configuration.py documents every knob): about 0.3 M parameters,
# fast enough to train for a few hundred steps on a CPU.
family: flow
encoder: bev                 # the BEV image with its 3D positional embedding (dexbev/policies/flow/encoders.py)
channels: [16, 32, 64]
width: 128
flow_steps: 10
height_range: [-0.3, 1.0]
bev_layers: [observed, robot]   # the BEV's channels besides RGB (dexbev/policies/flow/bev_input.py)
