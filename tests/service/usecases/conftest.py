import pytest

from service.settings import Settings
from service.usecases.context import open_context
from tests.helpers import store_paper_table
from workers.train import TrainConfig, train_policy

QUICK_POLICY = TrainConfig(epochs=400, lbfgs_iterations=300, ensemble=1, validation_points=((3.5, 1.3),))


@pytest.fixture
def settings(db_url, tmp_path):
    return Settings(database_url=db_url, checkpoint_dir=str(tmp_path / "ck"), run_jobs=False, db_retry_seconds=0)


@pytest.fixture
def ctx(settings):
    c = open_context(settings, migrate=True)
    yield c
    c.close()


@pytest.fixture
def paper_job(ctx):
    return store_paper_table(ctx.store)


@pytest.fixture
def trained(ctx, paper_job, tmp_path):
    return train_policy(ctx.store, config=QUICK_POLICY, checkpoint_dir=tmp_path / "ck")
