"""Fine-tuning the local LLM agent (SmolLM2-135M-Instruct) on exported episode conversations."""
