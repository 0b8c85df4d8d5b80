"""Whether a new password is too easy to guess: zxcvbn's estimate (offline, no network).

zxcvbn scores a password 0–4 from the guesses an attacker needs with dictionaries of
common passwords, names and words, keyboard walks, repeats and dates. Below
:data:`MIN_SCORE` (3: about 10^8 guesses, "safely unguessable" for an online attack
throttled as ``study.accounts`` throttles logins, and slow offline against argon2id) a
password is refused with zxcvbn's own hint. ``aaaaaaaaaa``, ``1111111111``,
``password123`` and ``qwertyuiop`` score 0.
"""

from __future__ import annotations

from zxcvbn import zxcvbn

MIN_SCORE = 3
SCORED_CHARACTERS = 100  # zxcvbn's cost grows with length; beyond this, length is enough


def weak_password_reason(password: str, *, user_inputs: list[str]) -> str | None:
    """None for a strong enough password, else a sentence saying why it is refused.

    ``user_inputs`` are words tied to the account (its email) that make a guess easier.
    """
    result = zxcvbn(password[:SCORED_CHARACTERS], user_inputs=[*user_inputs, "giveway"])
    if result["score"] >= MIN_SCORE:
        return None
    feedback = result["feedback"]
    hints = [feedback.get("warning") or "", *feedback.get("suggestions", [])]
    hint = " ".join(h.rstrip(".") + "." for h in hints if h)
    return f"this password is too easy to guess. {hint or 'Use a longer, less common one.'}"
