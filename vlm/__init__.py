"""vlm: the thesis' model side (loading, prompting, sampling, offline metrics, QLoRA fine-tuning)."""
