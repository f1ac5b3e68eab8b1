"""The deployment sequence of a chosen release scheme, as the mapping a sequence file holds
(deploy_ros.sequencing.write_sequence writes it with its checksum): uncoil, one release step per
hairpin set, tension, with the rates and timeouts of the structure file's planning section."""
from __future__ import annotations


class PlanningSettingMissing(ValueError):
    """The planning section lacks a value the sequence file needs; the message names it."""


def sequence_mapping(groups, planning: dict) -> dict:
    """The sequence of release scheme `groups` (squares released together, from the innermost)."""
    def get(key):
        if key not in planning:
            raise PlanningSettingMissing(f"planning.{key} is missing (needed for the sequence file)")
        return planning[key]

    actuators = {f"set{j + 1}": [f"set{j + 1}_arm{arm}" for arm in range(4)] for j in range(len(groups))}
    steps = [{"id": "uncoil", "kind": "uncoil", "rate_rad_s": get("uncoil_rate_rad_s"),
              "ack_timeout_s": get("uncoil_ack_timeout_s"), "settle_timeout_s": get("uncoil_settle_timeout_s")}]
    for j, group in enumerate(groups):
        steps.append({"id": f"release_set{j + 1}", "kind": "release", "set": f"set{j + 1}", "squares": list(group),
                      "ack_timeout_s": get("release_ack_timeout_s"),
                      "settle_timeout_s": get("release_settle_timeout_s")})
    steps.append({"id": "tension", "kind": "tension", "tension_n": get("tension_n"),
                  "ack_timeout_s": get("tension_ack_timeout_s"), "settle_timeout_s": get("tension_settle_timeout_s")})
    scheme_text = "|".join(",".join(str(s) for s in g) for g in groups)
    return {"id": f"{get('sequence_id')}-{scheme_text.replace('|', '-').replace(',', '')}",
            "description": f"written by deploy-ros plan: release scheme {scheme_text}",
            "actuators": actuators, "steps": steps}
