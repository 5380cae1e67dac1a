# Usage: twin_check.py DIR (after twin_dump DIR). numpy re-implementation of the PyTorch twin's semantics (nn.Conv1d padding_mode='circular',
# nn.GRU, nn.Linear) reading the JSON state_dict: checks layout and equations.
import json, sys
import numpy as np
d = json.load(open(sys.argv[1] + '/weights.json')); o = json.load(open(sys.argv[1] + '/outputs.json'))
meta = d.pop('meta'); T = lambda k: np.array(d[k]['data']).reshape(d[k]['shape'])
p = np.array(o['p']).reshape(7, 200)            # (frames, taps)
x = ((p - np.array(meta['standardisation']['mean'])) / np.array(meta['standardisation']['std']))[:, None, :]
def conv(x, w, b, stride, pad):                   # torch: F.pad(x, (pad, pad), 'circular') then conv
    xp = np.concatenate([x[..., -pad:], x, x[..., :pad]], axis=-1) if pad else x
    K = w.shape[2]; L = (xp.shape[-1] - K) // stride + 1
    cols = np.stack([xp[..., i*stride:i*stride+K] for i in range(L)], axis=-2)   # (N, C, L, K)
    return np.einsum('nclk,ock->nol', cols, w) + b[None, :, None]
for i, c in enumerate(meta['architecture']['convs']):
    x = conv(x, T(f'encoder.{2*i}.weight'), T(f'encoder.{2*i}.bias'), c['stride'], c['padding'])
    if i < 4: x = np.maximum(x, 0)
z = x.reshape(7, 50)
print('z max abs diff', np.abs(z - np.array(o['z']).reshape(7, 50)).max())
Wih, Whh, bih, bhh = T('gru.weight_ih_l0'), T('gru.weight_hh_l0'), T('gru.bias_ih_l0'), T('gru.bias_hh_l0')
h = np.zeros(64); sig = lambda v: 1/(1+np.exp(-v)); H = 64
for t in range(7):
    gi, gh = Wih @ z[t] + bih, Whh @ h + bhh
    r = sig(gi[:H] + gh[:H]); zz = sig(gi[H:2*H] + gh[H:2*H]); n = np.tanh(gi[2*H:] + r * gh[2*H:])
    h = (1 - zz) * n + zz * h
print('h max abs diff', np.abs(h - np.array(o['h'])).max())
y = T('perception.2.weight') @ np.tanh(T('perception.0.weight') @ h + T('perception.0.bias')) + T('perception.2.bias')
print('head diff', abs(y[0] - o['y']))
errors = [np.abs(z - np.array(o['z']).reshape(7, 50)).max(), np.abs(h - np.array(o['h'])).max(), abs(y[0] - o['y'])]
sys.exit(0 if max(errors) < 1e-12 else 1)
