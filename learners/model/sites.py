"""What a spec proposition means on the grid: which cells, and which agents can make it true.

A proposition is either a site name (``c``: holds when an agent capable of ``c`` is on one of
its cells; paper Problem 5) or ``SITE.AGENT`` (``c.A1``: holds when agent ``A1``, which must be
capable of ``c``, is on it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from tlkit.errors import ScenarioError

if TYPE_CHECKING:  # pragma: no cover
    from learners.model.scenario import Scenario

__all__ = ["Servers", "proposition_servers"]


@dataclass(frozen=True, slots=True)
class Servers:
    """The grounding of one proposition.

    Attributes:
        proposition: the proposition's name in the spec.
        site: the site it is about.
        cells: the site's cell indices.
        agents: indices of the agents that can make it true.
    """

    proposition: str
    site: str
    cells: tuple[int, ...]
    agents: tuple[int, ...]


def proposition_servers(scenario: Scenario, name: str) -> Servers:
    """Ground proposition ``name`` in ``scenario``.

    Raises:
        ScenarioError: no site (or agent) provides it, or no agent can serve it.
    """
    site, _, agent = name.partition(".")
    if site not in scenario.sites:
        raise ScenarioError(f"spec: proposition {name!r} is provided by no site "
                            f"(sites: {', '.join(scenario.sites)}; or SITE.AGENT)")
    if agent:
        if agent not in scenario.agent_names:
            raise ScenarioError(f"spec: proposition {name!r} names no agent (agents: {', '.join(scenario.agent_names)})")
        index = scenario.agent_names.index(agent)
        if site not in scenario.agents[index].capabilities:
            raise ScenarioError(f"spec: proposition {name!r} can be served by no agent: {agent} is not capable of "
                                f"{site} (agents[{index}].capabilities)")
        return Servers(name, site, scenario.sites[site], (index,))
    capable = tuple(i for i, a in enumerate(scenario.agents) if site in a.capabilities)
    if not capable:
        raise ScenarioError(f"spec: proposition {name!r} can be served by no agent (no agents[*].capabilities "
                            f"lists {site!r})")
    return Servers(name, site, scenario.sites[site], capable)
