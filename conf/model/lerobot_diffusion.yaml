# LeRobot's Diffusion Policy (lerobot.policies.diffusion, the installed lerobot 0.4.4), trained from scratch the way
# lerobot-train does (dexbev/policies/lerobot/training.py) on our demos exported as a LeRobot dataset, and stepped in the
# benchmark as it is (dexbev/policies/lerobot/controller.py). Everything not listed under `policy` is LeRobot's
# default: 2 observation steps, a 16-step horizon of which 8 are executed, the ResNet-18 with group norm and
# spatial softmax, epsilon prediction over 100 training timesteps.
family: lerobot
type: lerobot_diffusion
cameras: [agentview, robot0_eye_in_hand]
image_size: [96, 96]                  # CPU: the dataset is exported at 96² (the demos are 128²)
policy:
  pretrained_backbone_weights: null   # LeRobot's default too: nothing downloaded
  # CPU: the U-Net at a quarter width (LeRobot: 512, 1024, 2048): 29.6 M parameters instead of 267 M; at the
  # default width one training sample took ~1.7 s and one chunk ~66 s (100 DDPM steps) on one core.
  down_dims: [128, 256, 512]
  # CPU: DDIM with 10 inference steps instead of DDPM's 100 (the same trained model; sampling 10x faster).
  noise_scheduler_type: DDIM
  num_inference_steps: 10
