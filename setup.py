"""biped_suite: a dm_control domain for a passive-dynamics biped, and a PyTorch SAC agent."""

import setuptools

setuptools.setup(
    name='biped_suite',
    version='0.1.0',
    description=('dm_control composer domain of an underactuated passive biped, and a SAC '
                 'agent that walks, runs and switches gait from one speed command.'),
    python_requires='>=3.10',
    packages=setuptools.find_packages(include=['biped_suite', 'agents', 'agents.*']) + [
        'biped_suite.xml'],
    # xml/ sits at the top of the source tree and installs as biped_suite/xml/.
    package_dir={'biped_suite.xml': 'xml'},
    package_data={'biped_suite.xml': ['*.xml'], 'agents': ['pretrained/*']},
    install_requires=[
        'dm-control>=1.0.20',
        'mujoco>=3.1',
        'dm-env>=1.6',
        'numpy>=1.24',
        'absl-py>=1.0',
        'torch>=2.4,<3',  # 2.4: the fused Adam kernel on CPU
        'safetensors>=0.4',
        'matplotlib>=3.7',
    ],
    extras_require={
        'sweep': ['ray>=2.9'],                # agents.sweep: many trainings, locally or on a cluster
        # The tests cover agents.sweep, and a third-party agent beside the environment.
        'test': ['pytest>=7', 'ray>=2.9', 'stable-baselines3>=2.0', 'shimmy[dm-control]>=1.0'],
        'bench': ['stable-baselines3>=2.0', 'gymnasium>=0.29'],
    },
)
