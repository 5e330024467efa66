"""Falsification (`dpctl falsify`) and operating envelopes (`dpctl envelope`).

    from dpctl.falsify.load import load_falsify
    from dpctl.falsify.adversary import build_problem
    from dpctl.falsify.batch import BatchEvaluator
    from dpctl.falsify.search import run_search

    space = build_problem(load_falsify("scenarios/falsify/fig7-adversarial-current.yaml"))
    with BatchEvaluator(workers=2) as ev:
        run = run_search(space, ev, method="cmaes", budget=300, seed=1)
    run.best["margin"], run.first_counterexample
"""
