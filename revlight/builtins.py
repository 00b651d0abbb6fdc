"""The built-in components, listed lazily: kind -> {name: "module:Attr"}.

Nothing here is imported until it is built; ``python -m revlight task=list`` shows the table.
Add a built-in by writing its module and one line below, plus its config in ``conf/<kind>/``.
"""

BUILTINS: dict[str, dict[str, str]] = {
    "filter": {
        "none": "revlight.filters.basic:KeepValid",
    },
    "task": {
        "list": "revlight.tasks.list:list_components",
    },
}
