# LeRobot's ACT (lerobot.policies.act, the installed lerobot 0.4.4), trained from scratch the way lerobot-train
# does (dexbev/policies/lerobot/training.py) on our demos exported as a LeRobot dataset, and stepped in the benchmark as
# it is (dexbev/policies/lerobot/controller.py). Everything not listed under `policy` is LeRobot's default.
family: lerobot
type: lerobot_act
cameras: [agentview, robot0_eye_in_hand]
# CPU: the dataset is exported at 96² (the demos are 128²). ResNet-18 at 128² trains ~40% slower per sample here.
image_size: [96, 96]
policy:
  pretrained_backbone_weights: null   # from scratch: nothing downloaded (LeRobot's default loads ImageNet weights)
  # CPU: the transformer at half width (LeRobot: 512 / 3200): 18.7 M parameters instead of 51.6 M, 1.9x faster.
  dim_model: 256
  dim_feedforward: 1024
  # The chunk covers the same 2 s as LeRobot's default of 100 steps at ALOHA's 50 Hz: 40 steps at robosuite's
  # 20 Hz, all executed before the next prediction (as LeRobot's n_action_steps = chunk_size).
  chunk_size: 40
  n_action_steps: 40
