"""What the signing tests share."""


def check(verifier, principal, counter, stamp_s, now_s, body, signature):
    """The verifier's whole check, as a signed subscription makes it: the free part, then the signature."""
    return (verifier.precheck(principal, counter, stamp_s, now_s, signature)
            or verifier.signature_problem(principal, body, signature))
