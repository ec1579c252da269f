# The fine-tuned agent's stages (demonstrations -> export -> finetune). They are not part of the
# default `dvc repro` yet: the agent they make does not beat the paper's text-davinci-003 (30% on the
# paper protocol, docs/finetune.md), and the stage costs more than its 10-minute budget on 2 cores.
# To run them with `dvc repro`, append this block to the `stages:` of dvc.yaml, add `finetuned` to
# `generate.agents` in params.yaml and `models/agent` to the deps of both generate stages.
  # ---- the fine-tuned agent: demonstrations -> export -> finetune -------------------------------
  demonstrations:
    cmd: matcha demonstrations --out demonstrations
    deps:
      - models/sound.pt
      - models/perception.json
      - datasets/ycb_impact/clips.parquet
      - datasets/ycb_impact/clips
      - pipeline
      - training
    params:
      - agent
      - world
      - generate.sound_modes
      - finetune.demo_agent
      - finetune.demo_protocol
      - finetune.demo_objects
      - finetune.demo_episodes
      - finetune.demo_first_seed
    outs:
      - demonstrations:
          persist: true   # a re-run resumes, as generate does (one folder per object count and sound mode)

  export:
    cmd: >-
      matcha export demonstrations --out datasets/demonstrations --agent ${finetune.demo_agent}
      --successful-only --val-fraction ${finetune.val_fraction} --prompt ${finetune.prompt}
    deps:
      - demonstrations    # every sound mode's folder (the demonstrations outs) lies inside it
      - pipeline/export
      - pipeline/agent/prompts
    params:
      - finetune.demo_agent
      - finetune.val_fraction
      - finetune.prompt
    outs:
      - datasets/demonstrations

  finetune:
    cmd: matcha finetune datasets/demonstrations --out models/agent
    deps:
      - datasets/demonstrations
      - finetune
      - pipeline/agent/backends/gguf.py   # where the base model file is found
    params:
      - seed
      - finetune
    outs:
      - models/agent
    metrics:
      - metrics/finetune.json
    plots:
      - plots/finetune_loss.csv:
          template: linear
          x: step
          y: train_loss
          title: Fine-tune of the LLM agent (train loss per step)
      - plots/finetune_loss.png

