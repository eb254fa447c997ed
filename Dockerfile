# HO-GCN prediction service: a slim CPU image with the bundled model.
#   docker build -t hogcn .
#   docker run -p 8000:8000 -p 8080:8080 hogcn      # API on :8000, viewer on :8080
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    PIP_DISABLE_PIP_VERSION_CHECK=1

WORKDIR /app

# Dependencies in their own layer: rebuilt only when pyproject.toml changes. torch comes from
# its CPU index (PyPI's Linux build carries CUDA, several GB).
COPY pyproject.toml ./
RUN python -c "import tomllib; print('\n'.join(tomllib.load(open('pyproject.toml', 'rb'))['project']['dependencies']))" > /tmp/requirements.txt \
    && pip install --extra-index-url https://download.pytorch.org/whl/cpu -r /tmp/requirements.txt \
    && rm /tmp/requirements.txt

# The code, the descriptor cache, the bundled checkpoints and the demo takes.
COPY README.md ./
COPY capture ./capture
COPY descriptors ./descriptors
COPY model ./model
COPY server ./server
COPY viewer ./viewer
COPY hogcn ./hogcn
RUN pip install --no-deps . \
    && useradd --create-home --uid 10001 hogcn

USER 10001
EXPOSE 8000 8080
HEALTHCHECK --interval=15s --timeout=3s --start-period=60s --retries=3 \
    CMD ["python", "-c", "import sys, urllib.request; sys.exit(urllib.request.urlopen('http://127.0.0.1:8000/health/ready', timeout=2).status != 200)"]
CMD ["hogcn", "serve", "--host", "0.0.0.0", "--port", "8000", "--viewer-port", "8080"]
