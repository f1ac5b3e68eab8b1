"""Command security: Ed25519 signatures on release and coil commands, and the command gate
(authentication, replay, expiry) every actuator core applies before acting."""
