"""Requests schemathesis found answered with a 5xx, kept as plain regression tests."""

from __future__ import annotations

from fastapi.testclient import TestClient


def test_a_planet_of_a_huge_level_is_refused_with_a_message(client: TestClient) -> None:
    # was a 500: the face count 4·4^448247 is too long to print in the message
    for path in ("/api/planet/build", "/api/planet/simulate"):
        r = client.post(path, json={"levels": 448247, "seed": 1})
        assert r.status_code == 400, (path, r.text)
        assert "up to level" in r.json()["error"]
