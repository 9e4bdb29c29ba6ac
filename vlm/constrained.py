"""Grammar-constrained decoding: an llguidance token mask per row, applied as a transformers LogitsProcessor.

Library choice (issue 14): llguidance (PyPI `llguidance`, the Rust engine behind Guidance and vLLM/SGLang's
structured outputs). It installs as one abi3 wheel with no dependencies, runs on CPU, reads any fast
Hugging Face tokenizer (`llguidance.hf.from_tokenizer`) and Lark grammars (recursive ones included), and
computes the masks of a batch in parallel on the host (`LLExecutor`). xgrammar would pull triton into a
CPU-only environment and transformers-cfg is unmaintained since 2025; outlines' transformers path needs
its own model wrapper.

`GrammarProcessor(tokenizer, grammars, prompt_len, eos_ids, max_new_tokens)` holds one `LLMatcher` and
one `vlm.grammar.TreeTracker` per batch row (its task's `Grammar`). At every step it feeds each live row's
last token to its matcher and tracker, fills the rows' allowed-token bitmask ([B, ceil(V/32)] int32, on
the host), copies it to the logits' device once, and sets every disallowed logit to -inf (vocabulary
entries past the tokenizer's, e.g. Qwen's padded 151,936 rows, are always disallowed). After the
grammar's last character only end-of-turn is allowed, so a row stops exactly when its tree is complete.

No sample is cut off: once a row's tokens left are within its tracker's `reserve() + margin()`, the
processor forces the tree's shortest completion (`TreeTracker.completion()`, tokenized once) token by
token from the next tag boundary; each forced token is checked against the grammar's mask first. A row
whose matcher ever fails (it cannot happen through this mask, but a caller may force tokens) gets
end-of-turn only: bad input ends the row, never the batch. `stats` counts mask time, steps and forced
completions for the cost-per-token figure.
"""

from __future__ import annotations

import functools
import time
from typing import Sequence


@functools.lru_cache(maxsize=8)
def _ll_tokenizer(tokenizer, eos: tuple[int, ...]):
    import llguidance.hf

    return llguidance.hf.from_tokenizer(tokenizer, eos_token=list(eos))


@functools.lru_cache(maxsize=256)
def _compiled(lark: str) -> str:
    import llguidance

    return llguidance.LLMatcher.grammar_from_lark(lark)


class GrammarProcessor:
    """transformers LogitsProcessor constraining row i of a batch to `grammars[i]` (a vlm.grammar.Grammar)."""

    def __init__(self, tokenizer, grammars: Sequence, *, prompt_len: int, eos_ids: Sequence[int],
                 max_new_tokens: int):
        import llguidance
        import torch

        self.tokenizer = tokenizer
        self.eos = tuple(sorted(set(int(e) for e in eos_ids)))
        self.lt = _ll_tokenizer(tokenizer, self.eos)
        self.matchers, self.trackers = [], []
        for g in grammars:
            m = llguidance.LLMatcher(self.lt, _compiled(g.lark), log_level=0)
            if m.is_error():
                raise ValueError(f"grammar does not compile: {m.get_error()}")
            self.matchers.append(m)
            self.trackers.append(g.tracker())
        self.prompt_len = prompt_len
        self.max_new_tokens = max_new_tokens
        n = len(grammars)
        self.done = [False] * n
        self.closing = [False] * n  # within reserve: force the completion at the next tag boundary
        self.forced: list[list[int] | None] = [None] * n  # the completion's tokens still to force
        self.words = (self.lt.vocab_size + 31) // 32
        self.bitmask = torch.full((n, self.words), -1, dtype=torch.int32)
        self.executor = llguidance.LLExecutor()
        self._bits = None
        self._text: dict[int, str] = {}
        self.stats = {"steps": 0, "mask_s": 0.0, "failed_rows": 0, "forced_rows": 0}

    def _unpack(self, device):
        import torch

        if self._bits is None or self._bits.device != device:
            self._bits = torch.arange(32, dtype=torch.int32, device=device)
        return self._bits

    def _piece(self, tok: int) -> str:
        if tok not in self._text:
            self._text[tok] = self.tokenizer.decode([tok], skip_special_tokens=False,
                                                   clean_up_tokenization_spaces=False)
        return self._text[tok]

    def _advance(self, i: int, tok: int, left: int) -> None:
        """Row i consumed `tok`; `left` tokens remain after it. Start forcing the completion when due."""
        m, t = self.matchers[i], self.trackers[i]
        if tok in self.eos or not m.consume_token(tok):
            self.done[i] = True
            self.stats["failed_rows"] += tok not in self.eos
            return
        t.feed(self._piece(tok))
        if self.forced[i] is not None:
            self.forced[i] = self.forced[i][1:] if self.forced[i] and self.forced[i][0] == tok else None
            return
        if t.started and not t.closed and left <= t.reserve() + t.margin():
            self.closing[i] = True
        if self.closing[i] and t.at_boundary:
            self.closing[i] = False
            self.forced[i] = self.tokenizer.encode(t.completion(), add_special_tokens=False)
            self.stats["forced_rows"] += 1

    def __call__(self, input_ids, scores):
        import numpy as np
        import torch
        from llguidance.torch import fill_next_token_bitmask_par

        t0 = time.perf_counter()
        step = input_ids.shape[1] - self.prompt_len
        if step > 0:
            last = input_ids[:, -1].tolist()  # the one host sync per step that a host-side grammar needs
            for i, tok in enumerate(last):
                if not self.done[i]:
                    self._advance(i, tok, self.max_new_tokens - step)
        live = [(m, i) for i, m in enumerate(self.matchers) if not self.done[i] and not m.is_error()]
        self.bitmask.fill_(0)
        if live:
            fill_next_token_bitmask_par(self.executor, live, self.bitmask)
        words = self.bitmask.numpy().view(np.uint32)
        for i, d in enumerate(self.done):
            if d or self.matchers[i].is_error():  # finished rows: end-of-turn only (transformers pads them)
                for e in self.eos:
                    words[i, e // 32] |= np.uint32(1 << (e % 32))
            elif self.forced[i]:  # forcing the completion: its next token only, if the grammar allows it
                f = self.forced[i][0]
                if f < self.words * 32 and words[i, f // 32] >> np.uint32(f % 32) & np.uint32(1):
                    words[i] = 0
                    words[i, f // 32] = np.uint32(1 << (f % 32))
                else:
                    self.forced[i] = None
        mask = self.bitmask.to(scores.device, non_blocking=True)
        bits = self._unpack(scores.device)
        allowed = ((mask.unsqueeze(-1) >> bits) & 1).reshape(mask.shape[0], -1).bool()
        vocab = scores.shape[1]
        if allowed.shape[1] >= vocab:
            allowed = allowed[:, :vocab]
        else:
            allowed = torch.cat([allowed, allowed.new_zeros(allowed.shape[0], vocab - allowed.shape[1])], dim=1)
        scores = scores.masked_fill(~allowed, float("-inf"))
        self.stats["steps"] += 1
        self.stats["mask_s"] += time.perf_counter() - t0
        return scores
