"""Orchestration: DAG model, content keys, artifact store, Prefect flow, CLI.

Knows nothing of robots: stages are reached only through the registry in dag.yaml.
"""
